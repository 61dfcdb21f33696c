// The one engine for batches of independent jobs: sweep points, reproduction runs,
// sensitivity samples and bisections, Monte Carlo samples, multi-start runs (and any batch
// of sampled plants). RunBatch(n, options, job) runs job(i) for every i in [0, n) and
// returns the n results in index order.
//
// Jobs run on threads inside this process and, when a Distributor is installed (tiltopt
// built with MPI and started by mpirun or srun: tiltopt/study/mpi_session.h), also across
// processes ("ranks"): rank r runs the indices i with i % size == r on its own threads, and
// every rank receives all n results (encoded with Wire below), so that what the command does
// next is the same on every rank. A job's result must depend on its index alone (a seeded
// sample derives its stream from the seed and i, never from a shared generator), so the
// results are the same, bit for bit, for any number of threads and ranks.
//
// A distributed batch is collective: every rank must call RunBatch with the same n, in the
// same order. The commands guarantee it by running the same code on every rank from the
// same input (rank 0 reads the input files for all: io::ReadInputFile). A batch started
// from inside a job (e.g. sampled plants inside a multi-start run) is not distributed and
// runs on the calling thread alone, in index order; a batch of one job runs it directly, so
// a batch inside it keeps all threads and ranks.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

namespace tiltopt {

// ---- Results between processes: a flat byte encoding, the same code for both directions.
//
// w(x) writes x (Writer) or reads it back into x (Reader). Handles arithmetic types and
// enums, std::string, std::vector, Eigen matrices, and any type T with a function
// `void Transfer(Wire& w, T& value)` found by argument-dependent lookup, which lists the
// fields once: `w(s.status)(s.t_end)(s.final_error);`. Doubles travel as their bytes, so a
// decoded result equals the original exactly (NaN payloads included). Both sides are the
// same binary (a cluster of one architecture), so no byte-order conversion.
class Wire {
 public:
  static Wire Writer(std::string* bytes) { return Wire(bytes, nullptr); }
  static Wire Reader(const std::string& bytes) { return Wire(nullptr, &bytes); }

  template <typename T>
  Wire& operator()(T& value) {
    if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      Raw(&value, sizeof value);
    } else if constexpr (std::is_same_v<T, std::string>) {
      size_t n = Size(value.size());
      if (in_ != nullptr) value.resize(n);
      Raw(value.data(), n);
    } else if constexpr (IsVector<T>::value) {
      size_t n = Size(value.size());
      if (in_ != nullptr) value.resize(n);
      for (auto& element : value) (*this)(element);
    } else if constexpr (std::is_base_of_v<Eigen::PlainObjectBase<T>, T>) {
      Eigen::Index rows = value.rows(), cols = value.cols();
      Raw(&rows, sizeof rows);
      Raw(&cols, sizeof cols);
      if (in_ != nullptr) value.resize(rows, cols);
      Raw(value.data(), sizeof(typename T::Scalar) * static_cast<size_t>(value.size()));
    } else {
      Transfer(*this, value);
    }
    return *this;
  }

  bool reading() const { return in_ != nullptr; }
  // Reader: true when every byte was consumed.
  bool AtEnd() const { return in_ == nullptr || position_ == in_->size(); }

 private:
  template <typename T>
  struct IsVector : std::false_type {};
  template <typename T, typename A>
  struct IsVector<std::vector<T, A>> : std::true_type {};

  Wire(std::string* out, const std::string* in) : out_(out), in_(in) {}
  size_t Size(size_t n) {
    Raw(&n, sizeof n);
    return n;
  }
  // Copies `size` bytes to the output, or from the input into `data`; a truncated input is
  // a programming error (the two sides disagree on a Transfer) and aborts.
  void Raw(void* data, size_t size);

  std::string* out_;
  const std::string* in_;
  size_t position_ = 0;
};

// ---- The other processes of a distributed run.
class Distributor {
 public:
  virtual ~Distributor() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Collective: every rank's `mine`, in rank order.
  virtual std::vector<std::string> AllGather(const std::string& mine) const = 0;
  // Collective: rank 0's *bytes replace every other rank's.
  virtual void Broadcast(std::string* bytes) const = 0;
};

// Installs the process-wide distributor (null, the default: this process alone). The caller
// keeps it alive while installed. Call from the main thread before any batch runs.
void SetDistributor(const Distributor* distributor);

// The distributor a batch started here would use: the installed one when it spans more than
// one process and no batch is running on this thread already; else null.
const Distributor* ActiveDistributor();

// True unless this process is a rank other than 0 of a distributed run: the one process
// that reports and writes results.
bool IsRootProcess();

// Collective in a distributed run: rank 0's `value` on every rank (else `value`). For the
// decisions rank 0 alone makes, e.g. whether the output directory may be written.
int FromRoot(int value);

// The number of threads a batch of n jobs uses for `jobs` (<= 0: one per hardware thread).
int EffectiveJobs(int jobs, int n);

namespace internal {
// The thread part of RunBatch: body(k) once for each k in [0, count), on up to `jobs`
// threads (one when called from inside a job), marking each thread as inside a batch.
// after_each(local_done, k) is serialized.
void RunOnThreads(int count, int jobs, const std::function<void(int)>& body,
                  const std::function<void(int local_done, int k)>& after_each);
[[noreturn]] void WireUnderrun();
}  // namespace internal

// An on_done for RunBatch that calls progress(done, failed): failed counts the results so
// far for which is_failed(result) holds (on_done is serialized, so the count is never
// ahead of `done`). Empty when progress is.
template <typename R, typename IsFailed>
std::function<void(int, const R&)> CountingFailures(
    const std::function<void(int done, int failed)>& progress, IsFailed is_failed) {
  if (!progress) return nullptr;
  return [progress, is_failed, failed = 0](int done, const R& result) mutable {
    if (is_failed(result)) ++failed;
    progress(done, failed);
  };
}

// Runs job(i) (returning R) for i in [0, n) on `jobs` threads in this process (<= 0: one
// per hardware thread) and across the ranks of a distributed run; returns the results in
// index order. job must be safe to call concurrently and must not throw (an escaping
// exception terminates the process). R: default-constructible, Wire-transferable, not bool.
//
// on_done(done, result), when set, is called after each job this process completes,
// serialized (never concurrently), with that job's result and the number of the batch's
// jobs done: exact in one process; across ranks an estimate for progress displays (this
// rank's count scaled to n), and only this rank's results are seen.
template <typename R, typename Job>
std::vector<R> RunBatch(int n, int jobs, const Job& job,
                        const std::function<void(int done, const R& result)>& on_done = nullptr) {
  static_assert(!std::is_same_v<R, bool>, "vector<bool> slots share bytes: use char");
  std::vector<R> results(n > 0 ? n : 0);
  if (n <= 0) return results;
  if (n == 1) {  // nothing to share: keep the threads and ranks for a batch inside the job
    results[0] = job(0);
    if (on_done) on_done(1, results[0]);
    return results;
  }
  const Distributor* d = ActiveDistributor();
  const int rank = d != nullptr ? d->rank() : 0;
  const int size = d != nullptr ? d->size() : 1;
  const int mine = rank < n ? (n - rank + size - 1) / size : 0;  // i = rank + k * size < n
  std::function<void(int, int)> after_each;
  if (on_done) {
    after_each = [&](int local_done, int k) {
      on_done(static_cast<int>(static_cast<long long>(local_done) * n / mine),
              results[rank + k * size]);
    };
  }
  internal::RunOnThreads(
      mine, jobs, [&](int k) { results[rank + k * size] = job(rank + k * size); }, after_each);
  if (d == nullptr) return results;

  // Every rank gets every result, so that what follows runs identically on all of them.
  std::string bytes;
  Wire writer = Wire::Writer(&bytes);
  for (int i = rank; i < n; i += size) writer(results[i]);
  const std::vector<std::string> all = d->AllGather(bytes);
  for (int r = 0; r < size; ++r) {
    if (r == rank) continue;
    Wire reader = Wire::Reader(all[r]);
    for (int i = r; i < n; i += size) reader(results[i]);
    if (!reader.AtEnd()) internal::WireUnderrun();
  }
  return results;
}

// RunBatch over groups of consecutive indices, a group one job of the engine: job(first,
// last) returns the results of [first, last), at most `group` (>= 1) of them (e.g. sampled
// plants run in lockstep, plant_batch.h). Returns the n results in index order, the same for
// any threads and ranks when each result depends on its index alone. on_done as RunBatch's,
// once per result: `done` counts this process's results, scaled across ranks as RunBatch
// scales its groups (exact in one process).
template <typename R, typename GroupJob>
std::vector<R> RunBatchInGroups(
    int n, int group, int jobs, const GroupJob& job,
    const std::function<void(int done, const R& result)>& on_done = nullptr) {
  const int groups = n > 0 ? (n + group - 1) / group : 0;
  std::function<void(int, const std::vector<R>&)> group_done;
  if (on_done) {
    group_done = [&on_done, n, groups_here = 0LL, done_here = 0LL](
                     int groups_done, const std::vector<R>& results) mutable {
      ++groups_here;
      for (const R& r : results) {
        ++done_here;
        on_done(static_cast<int>(std::min<long long>(n, done_here * groups_done / groups_here)), r);
      }
    };
  }
  const std::vector<std::vector<R>> parts = RunBatch<std::vector<R>>(
      groups, jobs, [&](int g) { return job(g * group, std::min(n, (g + 1) * group)); },
      group_done);
  std::vector<R> out;
  out.reserve(n > 0 ? n : 0);
  for (const std::vector<R>& part : parts) out.insert(out.end(), part.begin(), part.end());
  return out;
}

}  // namespace tiltopt
