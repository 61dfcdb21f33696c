// Small generic helpers for tests: run a command, make a temporary directory, read and
// write files.
#pragma once

#include <string>
#include <vector>

namespace tiltopt::testing {

// What a finished command produced.
struct CommandResult {
  int exit_code = -1;  // the command's exit status; 128 + N when killed by signal N
  std::string out;     // everything written to stdout
  std::string err;     // everything written to stderr
};

// Runs `command` with /bin/sh in directory `cwd` (empty: the current one), capturing
// stdout and stderr separately.
CommandResult RunCommand(const std::string& command, const std::string& cwd = "");

// Runs the tiltopt binary under test (TILTOPT_BINARY) with `args` in `cwd`.
CommandResult Tiltopt(const std::string& args, const std::string& cwd);

// Exit code, stdout and stderr of a result, for failure messages.
std::string Describe(const CommandResult& r);

// --set overrides for the paper's printed attitude gains (section 3.4), which violate its
// own condition (38).
extern const char kPaperGains[];

// Quotes `s` as one /bin/sh word.
std::string ShellQuote(const std::string& s);

// A fresh directory under the system temp dir, removed with its contents on destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "tiltopt-test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  // path() + "/" + name.
  std::string Path(const std::string& name) const;

 private:
  std::string path_;
};

// The whole file, or an empty string if it cannot be read.
std::string ReadFile(const std::string& path);
// Writes `contents` to `path`, creating parent directories; false on failure.
bool WriteFile(const std::string& path, const std::string& contents);
// The lines of `text`, without their newlines.
std::vector<std::string> Lines(const std::string& text);
// The names of the temporary files (*.tmp-PID) an atomic write leaves in `dir` while it runs
// (none once it has finished or been stopped); empty if `dir` does not exist.
std::vector<std::string> TempFiles(const std::string& dir);
// Whether a `gnuplot` is on PATH (the plots are skipped without one).
bool GnuplotInstalled();

}  // namespace tiltopt::testing
