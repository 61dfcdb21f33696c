#include "tiltopt/core/parallel.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

namespace tiltopt {

int EffectiveJobs(int jobs, int n) {
  if (jobs <= 0) jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, std::min(jobs, n));
}

void ParallelFor(int n, int jobs, const std::function<void(int)>& body,
                 const std::function<void(int)>& on_done) {
  if (n <= 0) return;
  const int threads = EffectiveJobs(jobs, n);
  std::atomic<int> next{0};
  std::mutex done_mutex;
  int done = 0;
  auto worker = [&] {
    for (int i = next++; i < n; i = next++) {
      body(i);
      if (on_done) {
        std::lock_guard<std::mutex> lock(done_mutex);
        on_done(++done);
      }
    }
  };
  if (threads == 1) {
    worker();
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& th : pool) th.join();
}

}  // namespace tiltopt
