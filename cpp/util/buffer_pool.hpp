// Memory kept for large query outputs.
//
// The first write to freshly mapped memory costs the kernel a page fault and a zeroed page every
// 4 KB; a batch query writing its outputs to new memory pays that inside its own loop. Buffers
// handed back when their arrays die are kept, within limits, and serve later outputs of a size
// they fit, so a loop of batch calls writes into memory that is already mapped.
#pragma once

#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

namespace fieldplan {

// Frees a buffer's bytes with the alignment they were allocated with.
struct AlignedFree {
  size_t alignment = 0;
  void operator()(std::byte* p) const;
};

struct Buffer {
  std::unique_ptr<std::byte[], AlignedFree> bytes;
  size_t capacity = 0;  // [bytes]
};

class BufferPool {
 public:
  static constexpr size_t kMinBytes = size_t{1} << 16;  // smaller blocks: malloc's heap reuses them already
  static constexpr size_t kMaxKept = 16;
  static constexpr size_t kMaxKeptBytes = size_t{128} << 20;
  // From this size on, buffers start on a 2 MB boundary and ask the kernel for huge pages (as
  // numpy does for its own arrays): a first write then faults once per 2 MB instead of per 4 KB.
  static constexpr size_t kHugePageBytes = size_t{4} << 20;

  static BufferPool& instance();

  // A buffer of at least `bytes` (uninitialised): the smallest kept one of at most twice that, or a new one.
  Buffer take(size_t bytes);
  // Keeps b for reuse, dropping the oldest kept buffers to stay within the limits (b alone beyond
  // them is freed).
  void give(Buffer b);
  // Bytes held by kept buffers.
  size_t kept_bytes() const;

 private:
  mutable std::mutex mutex_;
  std::vector<Buffer> kept_;  // oldest first
  size_t kept_bytes_ = 0;
};

}  // namespace fieldplan
