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

// A free-form one-line status on stderr (e.g. optimize's "412 evaluations, best 0.0213,
// ..."), with the same rules as ProgressLine: redrawn in place at most ten times a second,
// only when stderr is a terminal.
class StatusLine {
 public:
  StatusLine();
  ~StatusLine();  // ends the line if anything was drawn

  // Redraws with `text` unless the last draw was under 100 ms ago (from one thread at a
  // time). The caller may build `text` only when Due() says it would be drawn.
  void Update(const std::string& text);
  bool Due() const;
  // Draws `text` regardless of the rate limit and ends the line.
  void Finish(const std::string& text);

  bool enabled() const { return enabled_; }

 private:
  void Draw(const std::string& text);

  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace tiltopt::cli
