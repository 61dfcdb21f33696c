#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace tiltopt::cli {

ProgressLine::ProgressLine(std::string label, std::string unit, int total)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      enabled_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressLine::~ProgressLine() {
  if (drawn_) std::fputc('\n', stderr);
}

void ProgressLine::Update(int done, int failed) {
  last_done_ = done;
  last_failed_ = failed;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (done < total_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  Draw(done, failed);
}

void ProgressLine::Finish() {
  if (!enabled_) return;
  Draw(last_done_, last_failed_);
  std::fputc('\n', stderr);
  drawn_ = false;
}

void ProgressLine::Draw(int done, int failed) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  char left[48] = "";
  if (done > 0 && done < total_) {
    std::snprintf(left, sizeof left, ", ~%.1f s left", elapsed * (total_ - done) / done);
  }
  // \r and a clear-to-end-of-line: the line shrinks as the estimate does.
  std::fprintf(stderr, "\r[%s] %d/%d %s, %d failed, %.1f s elapsed%s\033[K", label_.c_str(), done,
               total_, unit_.c_str(), failed, elapsed, left);
  std::fflush(stderr);
  drawn_ = true;
}

StatusLine::StatusLine()
    : enabled_(::isatty(STDERR_FILENO) == 1),
      last_draw_(std::chrono::steady_clock::now() - std::chrono::seconds(1)) {}

StatusLine::~StatusLine() {
  if (drawn_) std::fputc('\n', stderr);
}

bool StatusLine::Due() const {
  return enabled_ &&
         std::chrono::steady_clock::now() - last_draw_ >= std::chrono::milliseconds(100);
}

void StatusLine::Update(const std::string& text) {
  if (!Due()) return;
  Draw(text);
}

void StatusLine::Finish(const std::string& text) {
  if (!enabled_) return;
  Draw(text);
  std::fputc('\n', stderr);
  drawn_ = false;
}

void StatusLine::Draw(const std::string& text) {
  last_draw_ = std::chrono::steady_clock::now();
  std::fprintf(stderr, "\r%s\033[K", text.c_str());
  std::fflush(stderr);
  drawn_ = true;
}

}  // namespace tiltopt::cli
