#include "tiltopt/core/batch.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <thread>

namespace tiltopt {
namespace {

std::atomic<const Distributor*> g_distributor{nullptr};
thread_local int g_batch_depth = 0;  // > 0 while this thread runs a batch's job

}  // namespace

void Wire::Raw(void* data, size_t size) {
  if (out_ != nullptr) {
    out_->append(static_cast<const char*>(data), size);
    return;
  }
  if (size > in_->size() - position_) internal::WireUnderrun();
  if (size > 0) std::memcpy(data, in_->data() + position_, size);
  position_ += size;
}

void SetDistributor(const Distributor* distributor) { g_distributor.store(distributor); }

const Distributor* ActiveDistributor() {
  const Distributor* d = g_distributor.load();
  return d != nullptr && d->size() > 1 && g_batch_depth == 0 ? d : nullptr;
}

bool IsRootProcess() {
  const Distributor* d = g_distributor.load();
  return d == nullptr || d->rank() == 0;
}

int FromRoot(int value) {
  const Distributor* d = ActiveDistributor();
  if (d == nullptr) return value;
  std::string bytes;
  if (d->rank() == 0) Wire::Writer (&bytes)(value);
  d->Broadcast(&bytes);
  Wire::Reader(bytes)(value);
  return value;
}

int EffectiveJobs(int jobs, int n) {
  if (jobs <= 0) jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, std::min(jobs, n));
}

namespace internal {

void RunOnThreads(int count, int jobs, const std::function<void(int)>& body,
                  const std::function<void(int, int)>& after_each) {
  if (count <= 0) return;
  const int threads = g_batch_depth > 0 ? 1 : EffectiveJobs(jobs, count);
  std::atomic<int> next{0};
  std::mutex done_mutex;
  int done = 0;
  auto worker = [&] {
    ++g_batch_depth;
    for (int k = next++; k < count; k = next++) {
      body(k);
      if (after_each) {
        std::lock_guard<std::mutex> lock(done_mutex);
        after_each(++done, k);
      }
    }
    --g_batch_depth;
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& th : pool) th.join();
}

void WireUnderrun() {
  std::fprintf(stderr, "tiltopt: internal error: a batch result did not decode as encoded\n");
  std::abort();
}

}  // namespace internal
}  // namespace tiltopt
