// SIGINT and SIGTERM (Ctrl-C, and what batch schedulers such as Slurm send before they
// kill a job) for the commands.
//
// While an InterruptGuard lives, the first signal raises a stop flag that the running
// computation polls (RunOptions::stop, SolverOptions::stop) to end early with what it has;
// every later signal is only recorded, so a second Ctrl-C while results are being written
// cannot kill the process mid-write. After the guard, the previous dispositions return.
#pragma once

#include <atomic>

namespace tiltopt::cli {

class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

  // The flag raised by the first signal (for RunOptions::stop / SolverOptions::stop).
  static const std::atomic<bool>* flag();
  static bool interrupted();
  // The first signal received (SIGINT or SIGTERM), 0 if none.
  static int signal_number();
  // 128 + the first signal (130 for SIGINT, 143 for SIGTERM), the shell's convention; 0 if
  // none was received.
  static int exit_code();
};

}  // namespace tiltopt::cli
