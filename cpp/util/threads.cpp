#include "util/threads.hpp"

#include <chrono>
#include <cstdlib>
#include <exception>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define FIELDPLAN_PAUSE() _mm_pause()
#else
#define FIELDPLAN_PAUSE() ((void)0)
#endif

namespace fieldplan {
namespace {

thread_local bool inside_call = false;

// A worker spins this long for the next call before it sleeps: calls in quick succession
// (a planner's batches) then find it awake, and an idle process stops using the core soon.
constexpr auto kSpin = std::chrono::microseconds(50);

int default_threads() {
  if (const char* env = std::getenv("FIELDPLAN_NUM_THREADS")) {
    const int n = std::atoi(env);
    if (n >= 1) return n;
  }
  const unsigned hw = std::thread::hardware_concurrency();
  return hw >= 1 ? static_cast<int>(hw) : 1;
}

}  // namespace

ThreadPool& ThreadPool::instance() {
  static ThreadPool pool(default_threads());
  return pool;
}

ThreadPool::ThreadPool(int n) : size_(std::max(1, n)) {}

ThreadPool::~ThreadPool() { stop(); }

void ThreadPool::start(int n) {
  stopping_ = false;
  const int64_t now = generation_.load();  // before the call that starts them
  for (int i = 1; i < n; ++i) threads_.emplace_back([this, i, now] { worker(i, now); });
}

void ThreadPool::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    ++generation_;
  }
  wake_.notify_all();
  for (std::thread& t : threads_) t.join();
  threads_.clear();
}

void ThreadPool::resize(int n) {
  std::lock_guard<std::mutex> call(call_mutex_);
  stop();
  size_ = std::max(1, n);
}

void ThreadPool::worker(int index, int64_t seen) {
  for (;;) {
    const auto spin_until = std::chrono::steady_clock::now() + kSpin;
    for (int k = 0;; ++k) {
      if (generation_.load(std::memory_order_acquire) != seen) break;
      if ((k & 63) == 63 && std::chrono::steady_clock::now() > spin_until) break;
      FIELDPLAN_PAUSE();
    }
    const std::function<void(int)>* work;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return generation_ != seen; });
      seen = generation_;
      if (stopping_) return;
      if (index > wanted_) continue;
      work = work_;
    }
    inside_call = true;
    (*work)(index);
    inside_call = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }
}

void ThreadPool::run(int n, const std::function<void(int)>& work) {
  if (n <= 1 || size_ <= 1 || inside_call) {
    for (int t = 0; t < n; ++t) work(t);
    return;
  }
  std::lock_guard<std::mutex> call(call_mutex_);
  if (threads_.empty()) start(size_);
  const int k = std::min(n, size_);
  std::exception_ptr error;
  std::mutex error_mutex;
  const std::function<void(int)> guarded = [&](int t) {
    try {
      work(t);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  };
  {
    std::lock_guard<std::mutex> lock(mutex_);
    work_ = &guarded;
    wanted_ = k - 1;
    pending_ = k - 1;
    ++generation_;
  }
  wake_.notify_all();
  inside_call = true;
  guarded(0);
  for (int t = k; t < n; ++t) guarded(t);
  inside_call = false;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    work_ = nullptr;
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace fieldplan
