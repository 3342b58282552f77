// Runs jobs 0..n-1 on up to `workers` threads; the first exception (in job order of
// failure) is rethrown on the caller's thread after every thread has stopped. Jobs that
// have not started when one fails are not started.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace swimcap::processing::pipeline {

inline void RunJobs(int jobs, int workers, const std::function<void(int)>& job) {
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto loop = [&] {
    for (int i = next++; i < jobs && !failed; i = next++) {
      try {
        job(i);
      } catch (...) {
        std::lock_guard lock(error_mutex);
        if (!error) error = std::current_exception();
        failed = true;
      }
    }
  };
  const int n = std::max(1, std::min(workers, jobs));
  std::vector<std::thread> threads;
  for (int t = 1; t < n; ++t) threads.emplace_back(loop);
  loop();
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace swimcap::processing::pipeline
