// A small pool of worker threads that share a call's configurations by claiming
// blocks from an atomic counter: a thread that starts late (an idle core wakes
// slowly on a VM) or runs on a busier core simply takes fewer blocks.
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace fieldplan {

// Configurations per claimed block (a block's outputs fill whole cache lines).
constexpr int64_t kBlock = 128;

// Hands out [begin, end) blocks of 0..n to any number of threads.
class BlockCounter {
 public:
  explicit BlockCounter(int64_t n) : n_(n) {}
  bool claim(int64_t& begin, int64_t& end) {
    begin = next_.fetch_add(kBlock, std::memory_order_relaxed);
    if (begin >= n_) return false;
    end = std::min(n_, begin + kBlock);
    return true;
  }

 private:
  std::atomic<int64_t> next_{0};
  int64_t n_;
};

class ThreadPool {
 public:
  // The process-wide pool (threads are started on first use).
  static ThreadPool& instance();

  // Threads a parallel call may use, the caller included.
  int size() const { return size_; }
  // Resizes the pool (n >= 1); waits for a running call to end first.
  void resize(int n);

  // Runs work(t) for t = 0 .. n - 1 on min(n, size()) threads (the caller runs t = 0) and returns
  // when all are done. One call at a time; a nested call runs serially on the caller.
  void run(int n, const std::function<void(int)>& work);

  ~ThreadPool();

 private:
  explicit ThreadPool(int n);
  void start(int n);
  void stop();
  void worker(int index, int64_t seen);

  int size_ = 1;
  std::vector<std::thread> threads_;
  std::mutex call_mutex_;  // one call at a time
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* work_ = nullptr;
  int wanted_ = 0;          // threads the current call uses
  std::atomic<int64_t> generation_{0};  // incremented per call (under mutex_)
  int pending_ = 0;         // workers still running the current call
  bool stopping_ = false;
};

// f(begin, end) over claimed blocks of 0..N, on `threads` threads (<= 1, or one block: the caller).
template <class F>
void parallel_blocks(int64_t N, int threads, F&& f) {
  BlockCounter blocks(N);
  const std::function<void(int)> work = [&](int) {
    int64_t begin, end;
    while (blocks.claim(begin, end)) f(begin, end);
  };
  ThreadPool::instance().run((threads > 1 && N > kBlock) ? threads : 1, work);
}

}  // namespace fieldplan
