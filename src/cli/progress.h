// A one-line progress display on stderr for long commands (sweep, reproduce, optimize):
// "[label] 37/96 runs, 2 failed, 1.2 s elapsed, ~1.9 s left", redrawn in place at most ten
// times a second, and only when stderr is a terminal (quiet in pipes, logs and CI).
#pragma once

#include <chrono>
#include <string>

namespace tiltopt::cli {

class ProgressLine {
 public:
  // `unit` names what is counted ("points", "runs"); `total` how many there are.
  ProgressLine(std::string label, std::string unit, int total);
  ~ProgressLine();  // ends the line if anything was drawn

  // Called after each finished item (from one thread at a time).
  void Update(int done, int failed);
  // Draws the final state and ends the line.
  void Finish();

  bool enabled() const { return enabled_; }

 private:
  void Draw(int done, int failed);

  std::string label_, unit_;
  int total_;
  bool enabled_;
  bool drawn_ = false;
  int last_done_ = 0, last_failed_ = 0;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace tiltopt::cli
