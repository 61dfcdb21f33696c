#include "tiltopt/study/mpi_session.h"

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "tiltopt/core/batch.h"

#ifdef TILTOPT_HAVE_MPI
#include <mpi.h>
#endif

namespace tiltopt::study {
namespace {

#ifdef TILTOPT_HAVE_MPI

// MPI counts are int: a result set past 2 GiB per rank cannot travel in one call.
int CountOrDie(size_t n) {
  if (n > static_cast<size_t>(INT_MAX)) {
    std::fprintf(stderr, "tiltopt: error: batch results over 2 GiB cannot be gathered\n");
    MPI_Abort(MPI_COMM_WORLD, 3);
  }
  return static_cast<int>(n);
}

class MpiDistributor : public Distributor {
 public:
  MpiDistributor(int rank, int size) : rank_(rank), size_(size) {}
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  std::vector<std::string> AllGather(const std::string& mine) const override {
    int count = CountOrDie(mine.size());
    std::vector<int> counts(size_), offsets(size_);
    MPI_Allgather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
    size_t total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[r] = CountOrDie(total);
      total += static_cast<size_t>(counts[r]);
    }
    std::string all(total, '\0');
    CountOrDie(total);
    MPI_Allgatherv(mine.data(), count, MPI_BYTE, all.data(), counts.data(), offsets.data(),
                   MPI_BYTE, MPI_COMM_WORLD);
    std::vector<std::string> out(size_);
    for (int r = 0; r < size_; ++r) out[r] = all.substr(offsets[r], counts[r]);
    return out;
  }

  void Broadcast(std::string* bytes) const override {
    int count = CountOrDie(bytes->size());
    MPI_Bcast(&count, 1, MPI_INT, 0, MPI_COMM_WORLD);
    bytes->resize(count);
    MPI_Bcast(bytes->data(), count, MPI_BYTE, 0, MPI_COMM_WORLD);
  }

 private:
  int rank_, size_;
};

bool StartedByLauncher() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

#endif

}  // namespace

bool BuiltWithMpi() {
#ifdef TILTOPT_HAVE_MPI
  return true;
#else
  return false;
#endif
}

MpiSession::MpiSession(int* argc, char*** argv) {
#ifdef TILTOPT_HAVE_MPI
  if (!StartedByLauncher()) return;
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  joined_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  if (rank_ != 0) {  // one voice: rank 0 reports for all
    if (std::freopen("/dev/null", "w", stdout) == nullptr) std::fclose(stdout);
    if (std::freopen("/dev/null", "w", stderr) == nullptr) std::fclose(stderr);
  }
#else
  (void)argc;
  (void)argv;
#endif
}

MpiSession::~MpiSession() {
  if (distributor_ != nullptr) SetDistributor(nullptr);
#ifdef TILTOPT_HAVE_MPI
  if (joined_) MPI_Finalize();
#endif
}

void MpiSession::Distribute() {
#ifdef TILTOPT_HAVE_MPI
  if (!joined_ || size_ < 2 || distributor_ != nullptr) return;
  distributor_ = std::make_unique<MpiDistributor>(rank_, size_);
  SetDistributor(distributor_.get());
#endif
}

}  // namespace tiltopt::study
