#include "buffer_pool.hpp"

#include <utility>

namespace fieldplan {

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
  return {std::unique_ptr<std::byte[]>(new std::byte[bytes]), bytes};  // default-initialised: not zeroed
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
