// Worker threads that help the calling thread through a job of independent tasks; the
// hull carver starts one pool and keeps it (carving, table building and meshing run on
// it), and the articulated ICP shares one per thread count (matching and normal
// equations run on it, several jobs per iteration).
// The caller takes tasks too and returns once every task is done; it never waits for a
// worker that has not started yet (on a loaded machine a worker may wake late: it then
// finds its job's tasks all taken and goes back to sleep), so a job costs no thread
// start-up and is never slower than doing it alone. Jobs from several callers are run
// one after the other; a task must not start a job on the same pool.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace swimcap::processing::io {

class WorkerPool {
 public:
  using Task = std::function<void(int task, int slot)>;  // slot: 0 = caller, 1.. = workers

  /// threads - 1 workers (threads >= 1).
  explicit WorkerPool(int threads) {
    for (int w = 1; w < threads; ++w) workers_.emplace_back([this, w] { Work(w); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Caller plus workers: the distinct `slot` values a task can see.
  int slots() const { return static_cast<int>(workers_.size()) + 1; }

  /// Runs task(0 .. count - 1, slot) and returns when all are done; rethrows the first
  /// exception a task threw (the other tasks still run).
  void Run(int count, const Task& task) {
    if (count <= 0) return;
    std::lock_guard<std::mutex> serial(run_mutex_);
    auto job = std::make_shared<Job>();
    job->task = &task;
    job->count = count;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = job;
      posted_.fetch_add(1);
    }
    wake_.notify_all();
    Take(*job, 0);
    Spin([&] { return job->done.load() == count; });
    std::unique_lock<std::mutex> lock(mutex_);
    finished_.wait(lock, [&] { return job->done.load() == count; });
    job_.reset();
    if (job->error) std::rethrow_exception(job->error);
  }

 private:
  struct Job {
    const Task* task = nullptr;  // valid while tasks remain: the caller waits for all of them
    int count = 0;
    std::atomic<int> next{0}, done{0};
    std::exception_ptr error;  // the first task's exception, under mutex_
  };

  void Take(Job& job, int slot) {
    for (int i = job.next.fetch_add(1); i < job.count; i = job.next.fetch_add(1)) {
      try {
        (*job.task)(i, slot);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!job.error) job.error = std::current_exception();
      }
      if (job.done.fetch_add(1) + 1 == job.count) {
        std::lock_guard<std::mutex> lock(mutex_);  // the caller checks done under the lock
        finished_.notify_all();
      }
    }
  }

  // Jobs often come in quick runs (the ICP posts several per iteration): a worker that
  // just finished one, and the caller waiting for the last task, spin for a moment before
  // they sleep, as a wake-up from the condition variable costs more than a small job.
  template <typename Ready>
  static bool Spin(Ready ready) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(kSpinMicroseconds);
    while (!ready()) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::yield();
    }
    return true;
  }

  void Work(int slot) {
    std::shared_ptr<Job> seen;
    std::uint64_t posted = 0;
    for (;;) {
      std::shared_ptr<Job> job;
      Spin([&] { return posted_.load() != posted; });
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || (job_ && job_ != seen); });
        if (stop_) return;
        job = seen = job_;
        posted = posted_.load();
      }
      Take(*job, slot);
    }
  }

  std::mutex run_mutex_;  // one job at a time
  std::mutex mutex_;
  std::condition_variable wake_, finished_;
  static constexpr int kSpinMicroseconds = 200;
  std::shared_ptr<Job> job_;
  std::atomic<std::uint64_t> posted_{0};  // jobs posted so far (a spinning worker watches it)
  bool stop_ = false;
  std::vector<std::thread> workers_;
};

/// task(0 .. count - 1, slot) on `pool`, or in order on the calling thread (slot 0)
/// when pool is null.
inline void RunTasks(WorkerPool* pool, int count, const WorkerPool::Task& task) {
  if (pool) return pool->Run(count, task);
  for (int i = 0; i < count; ++i) task(i, 0);
}

}  // namespace swimcap::processing::io
