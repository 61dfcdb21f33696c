// The MPI side of the batch engine (tiltopt/core/batch.h): a process started by mpirun or
// srun joins MPI_COMM_WORLD, and the commands that share their work (sweep, reproduce,
// sensitivity, optimize) install its Distributor, so that every RunBatch spreads its jobs
// over the ranks, each rank running its share on --jobs threads.
//
// SPMD: every rank runs the same command on the same input. Rank 0 alone reads the input
// files (io::ReadInputFile broadcasts their bytes), decides whether the output directory
// may be written, prints and writes the results; the other ranks print nothing. The exit
// code of every rank is rank 0's.
//
// Built with MPI when CMake finds it (find_package(MPI COMPONENTS CXX), Debian's
// libopenmpi-dev); without it, or when the process was not started by a launcher, a session
// is the process alone.
#pragma once

#include <memory>

namespace tiltopt {
class Distributor;
}

namespace tiltopt::study {

// True when tiltopt was built with MPI.
bool BuiltWithMpi();

class MpiSession {
 public:
  // Joins MPI (MPI_Init_thread, MPI_THREAD_FUNNELED: only the main thread calls MPI) when
  // built with it and started by a launcher (OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK
  // in the environment), so that a plain `tiltopt ...` never starts an MPI runtime. On a
  // rank other than 0, stdout and stderr go to /dev/null.
  MpiSession(int* argc, char*** argv);
  ~MpiSession();  // MPI_Finalize
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }

  // Installs this session's Distributor for every batch that follows (a no-op alone).
  void Distribute();

 private:
  int rank_ = 0;
  int size_ = 1;
  bool joined_ = false;
  std::unique_ptr<Distributor> distributor_;
};

}  // namespace tiltopt::study
