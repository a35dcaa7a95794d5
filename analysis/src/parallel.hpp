#pragma once
// Tasks shared among threads, the basis of the trainers' determinism: task i writes only its own
// result slot and computes the same whichever worker runs it (a worker's workspace is scratch);
// callers reduce the slots in task order afterwards, so results do not depend on the number of
// workers or on which worker ran what. Workers take the next task from a shared counter, so a
// worker slowed down (by an interrupt, another process) takes fewer tasks instead of holding up
// the batch.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "anemone/analysis/eigen.hpp"

namespace anemone::analysis::detail {

// One step of a spin-wait: tells the CPU that this thread waits, so that it yields the core's
// resources to its sibling hyperthread and leaves the loop without a memory-order mis-speculation
// (x86 `pause`, arm64 `yield`). Elsewhere a plain poll.
inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

// `workers` - 1 threads that live as long as the pool. A training's batches take a millisecond
// or less, so both waits spin (up to kSpin) before they sleep: waking a sleeping thread costs
// tens to hundreds of microseconds on a virtual machine whose idle vCPU has halted; with waits
// that slept after a few microseconds the second thread gained nothing (bench/RESULTS.md).
// Worker 0 is the calling thread. One run() at a time; run() is not reentrant.
class WorkerPool {
 public:
  explicit WorkerPool(int workers) : workers_(std::max(workers, 1)) {
    errors_.resize(static_cast<std::size_t>(workers_));
    for (int w = 1; w < workers_; ++w) threads_.emplace_back([this, w] { loop(w); });
  }
  ~WorkerPool() {
    {
      std::lock_guard lock(mutex_);
      stop_.store(true);
    }
    start_.notify_all();
    for (auto& t : threads_) t.join();
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int workers() const { return workers_; }

  // Runs task(i, worker) for i in [0, n) on min(workers, n) workers, each task once, on whichever
  // worker takes it first. Rethrows the first exception (in worker order) after every task has
  // finished (a worker stops taking tasks after its first exception).
  void run(Index n, const std::function<void(Index, int)>& task) {
    const int used = static_cast<int>(std::min<Index>(workers_, n));
    if (used <= 1) {
      for (Index i = 0; i < n; ++i) task(i, 0);
      return;
    }
    task_ = &task;
    n_ = n;
    used_ = used;
    next_.store(0);
    pending_.store(used - 1);
    {
      std::lock_guard lock(mutex_);
      generation_.fetch_add(1, std::memory_order_release);
    }
    start_.notify_all();
    share(0);
    if (!spin([this] { return pending_.load(std::memory_order_acquire) == 0; })) {
      std::unique_lock lock(mutex_);
      done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
    }
    for (auto& e : errors_) {
      if (e) {
        std::exception_ptr first = e;
        for (auto& clear : errors_) clear = nullptr;
        std::rethrow_exception(first);
      }
    }
  }

 private:
  // How long a wait polls before it sleeps. Long enough to span the caller's serial work between
  // two batches (the reduction, the optimizer step: tens of microseconds), so that workers do
  // not sleep within a training; short enough not to matter when a pool sits idle.
  static constexpr std::chrono::microseconds kSpin{1000};

  // Polls `ready` for up to kSpin; true when it became true.
  template <typename Ready>
  static bool spin(Ready ready) {
    const auto until = std::chrono::steady_clock::now() + kSpin;
    for (;;) {
      for (int i = 0; i < 64; ++i) {
        if (ready()) return true;
        cpu_relax();
      }
      if (std::chrono::steady_clock::now() >= until) return ready();
    }
  }

  void share(int w) {
    try {
      for (Index i = next_.fetch_add(1); i < n_; i = next_.fetch_add(1)) (*task_)(i, w);
    } catch (...) {
      errors_[static_cast<std::size_t>(w)] = std::current_exception();
    }
  }

  void loop(int w) {
    unsigned long seen = 0;
    for (;;) {
      auto started = [&] {
        return stop_.load() || generation_.load(std::memory_order_acquire) != seen;
      };
      if (!spin(started)) {
        std::unique_lock lock(mutex_);
        start_.wait(lock, started);
      }
      if (stop_.load()) return;
      seen = generation_.load(std::memory_order_acquire);
      if (w >= used_) continue;  // this run needs fewer workers
      share(w);
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        std::lock_guard lock(mutex_);  // pairs with the caller's predicate check
        done_.notify_one();
      }
    }
  }

  const int workers_;
  std::vector<std::thread> threads_;
  std::vector<std::exception_ptr> errors_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  // Written by run() before the generation is published (release), read by workers after they
  // see it (acquire).
  const std::function<void(Index, int)>* task_ = nullptr;
  Index n_ = 0;
  int used_ = 0;
  std::atomic<Index> next_{0};  // the next task to take
  std::atomic<int> pending_{0};
  std::atomic<unsigned long> generation_{0};
  std::atomic<bool> stop_{false};
};

inline int resolve_threads(int threads) {
  if (threads > 0) return threads;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

}  // namespace anemone::analysis::detail
