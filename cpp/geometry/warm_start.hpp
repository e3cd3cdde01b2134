// GJK warm starts: the last simplex of each pair, kept for the pair's next query.
//
// Along a motion the closest features of a pair rarely change between two queries. GJK started
// from the pair's last simplex, its points re-posed, then often needs one support to confirm it
// instead of building it again. The re-posed points are points of the bodies at their new poses,
// so any kept simplex is a valid start: a stale one only costs iterations. Results agree with a
// cold start to GJK's tolerance, not bit for bit, so warm starts are only switched on by a caller
// whose queries form one deterministic sequence (a plan), and cleared when it begins.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/posed_body.hpp"

namespace fieldplan {

// A direct-mapped table of pair simplices, in the bodies' own frames.
class WarmStarts {
 public:
  static constexpr int kSlots = 1024;  // a power of two

  // Forgets every pair (in O(1): a slot counts only if it was kept since).
  void clear() {
    slots_.resize(kSlots);
    ++epoch_;
  }

  // Fills s with the re-posed last simplex of pair (A, B); s.n = 0 when none is kept.
  void seed(const PosedBody& A, const PosedBody& B, Simplex& s) const {
    s.n = 0;
    const int64_t key = pair_key(A, B);
    if (key < 0 || slots_.empty()) return;
    const Slot& slot = slots_[slot_of(key)];
    if (slot.key != key || slot.epoch != epoch_) return;
    for (int i = 0; i < slot.n; ++i) {
      s.a[i] = A.pose->apply(slot.a[i]);
      s.b[i] = B.pose->apply(slot.b[i]);
      s.w[i] = s.a[i] - s.b[i];
    }
    s.n = slot.n;
  }

  // Keeps s as the last simplex of pair (A, B).
  void keep(const PosedBody& A, const PosedBody& B, const Simplex& s) {
    const int64_t key = pair_key(A, B);
    if (key < 0 || slots_.empty()) return;
    Slot& slot = slots_[slot_of(key)];
    slot.key = key;
    slot.epoch = epoch_;
    slot.n = s.n;
    const Vec3 ta = A.pose->translation(), tb = B.pose->translation();
    for (int i = 0; i < s.n; ++i) {
      slot.a[i] = A.pose->rotate_inv(s.a[i] - ta);
      slot.b[i] = B.pose->rotate_inv(s.b[i] - tb);
    }
  }

 private:
  struct Slot {
    int64_t key = -1;
    uint64_t epoch = 0;
    int n = 0;
    Vec3 a[4], b[4];
  };
  static int64_t pair_key(const PosedBody& A, const PosedBody& B) {
    if (A.id < 0 || B.id < 0) return -1;
    return (static_cast<int64_t>(A.id) << 32) | static_cast<uint32_t>(B.id);
  }
  static size_t slot_of(int64_t key) {
    const uint64_t h = static_cast<uint64_t>(key) * 0x9E3779B97F4A7C15ull;
    return static_cast<size_t>(h >> 54) & (kSlots - 1);
  }
  std::vector<Slot> slots_;
  uint64_t epoch_ = 0;
};

}  // namespace fieldplan
