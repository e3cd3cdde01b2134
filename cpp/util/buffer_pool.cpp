#include "util/buffer_pool.hpp"

#include <new>
#include <utility>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace fieldplan {

namespace {

constexpr size_t kHugePage = size_t{2} << 20;

Buffer allocate(size_t bytes) {
  const size_t alignment = bytes >= BufferPool::kHugePageBytes ? kHugePage : size_t{64};
  // operator new[] leaves the bytes uninitialised: nothing touches the pages before the query.
  Buffer b{{static_cast<std::byte*>(::operator new[](bytes, std::align_val_t{alignment})), AlignedFree{alignment}},
           bytes};
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (alignment == kHugePage) madvise(b.bytes.get(), bytes, MADV_HUGEPAGE);  // advice only: failure is harmless
#endif
  return b;
}

}  // namespace

void AlignedFree::operator()(std::byte* p) const { ::operator delete[](p, std::align_val_t{alignment}); }

BufferPool& BufferPool::instance() {
  static BufferPool pool;
  return pool;
}

Buffer BufferPool::take(size_t bytes) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    size_t best = kept_.size();
    for (size_t i = 0; i < kept_.size(); ++i) {
      const size_t c = kept_[i].capacity;
      if (c >= bytes && c / 2 <= bytes && (best == kept_.size() || c < kept_[best].capacity)) best = i;
    }
    if (best < kept_.size()) {
      Buffer b = std::move(kept_[best]);
      kept_.erase(kept_.begin() + static_cast<std::ptrdiff_t>(best));
      kept_bytes_ -= b.capacity;
      return b;
    }
  }
  return allocate(bytes);
}

void BufferPool::give(Buffer b) {
  if (b.capacity > kMaxKeptBytes) return;
  std::vector<Buffer> dropped;  // freed outside the lock
  const std::lock_guard<std::mutex> lock(mutex_);
  size_t drop = 0;
  while (kept_.size() - drop >= kMaxKept || kept_bytes_ + b.capacity > kMaxKeptBytes) {
    kept_bytes_ -= kept_[drop].capacity;
    dropped.push_back(std::move(kept_[drop++]));
  }
  kept_.erase(kept_.begin(), kept_.begin() + static_cast<std::ptrdiff_t>(drop));
  kept_bytes_ += b.capacity;
  kept_.push_back(std::move(b));
}

size_t BufferPool::kept_bytes() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return kept_bytes_;
}

}  // namespace fieldplan
