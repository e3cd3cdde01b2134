// Nearest-neighbour search over a growing set of joint-space configurations.
//
// The coordinates are kept by joint (one column per joint, nodes along it), so the scan runs over
// nodes in SIMD lanes (AVX2 where the CPU has it, chosen when the library loads); each node's
// squared distance is summed over the joints in their order, so the answer is bit for bit the
// one a row-by-row scan gives, whatever the instruction set.
#pragma once

#include <cstdint>
#include <vector>

namespace fieldplan {

class NearestSet {
 public:
  explicit NearestSet(int n) : n_(n), col_(n) {}

  int size() const { return size_; }
  // Appends configuration q (n values).
  void add(const double* q);
  // The node nearest q (the lowest index among equals) among those `skip` (nullptr: none) leaves
  // out, a byte per node; -1 when none is left.
  int nearest(const double* q, const char* skip = nullptr) const;

 private:
  int n_, size_ = 0;
  std::vector<std::vector<double>> col_;  // col_[d][i]: joint d of node i
  mutable std::vector<double> dist_;      // the scan's squared distances, reused
};

}  // namespace fieldplan
