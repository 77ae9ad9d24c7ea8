// The fused kernels' thread pool: a blocking one per call, shared by the fused sampler and the
// fused evaluator.
#pragma once

#include <ATen/Parallel.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <new>
#include <thread>
#include <vector>

namespace affordbench::engine {

// Runs task(i) for i in [0, tasks) on up to torch::get_num_threads() plain threads (as the fused
// sampler: blocking threads, not OpenMP's spinning workers).
template <typename Task>
inline void ParallelTasks(int64_t tasks, Task&& task) {
  std::atomic<int64_t> next{0};
  std::atomic<bool> failed{false};
  auto work = [&] {
    try {
      for (int64_t i = next++; i < tasks && !failed; i = next++) task(i);
    } catch (...) {  // only std::bad_alloc can come out of the kernels
      failed = true;
    }
  };
  const int64_t threads = std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), tasks));
  std::vector<std::thread> helpers;
  for (int64_t i = 1; i < threads; ++i) helpers.emplace_back(work);
  work();
  for (std::thread& t : helpers) t.join();
  if (failed) throw std::bad_alloc();
}

}  // namespace affordbench::engine
