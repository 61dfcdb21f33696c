// Pieces shared by the tiltopt subcommands: exit codes, the CONFIG / --set options and
// the one way every subcommand loads its configuration.
//
// Adding a subcommand: write src/cli/cmd_NAME.cc defining RegisterNAME() (see
// commands.h), declare it in commands.h and call it from main.cc.
#pragma once

#include <CLI/CLI.hpp>
#include <algorithm>
#include <functional>
#include <iosfwd>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/io/gnuplot.h"

namespace tiltopt::cli {

// Exit codes, documented in `tiltopt --help`.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;    // the run diverged/went singular, a condition fails
inline constexpr int kExitBadInput = 2;  // bad config, usage, refused output directory
inline constexpr int kExitIoError = 3;   // results could not be written

// What the selected subcommand runs after the command line has been parsed; returns the
// exit code. Running outside CLI11's callback keeps our errors apart from CLI11's.
using CommandRunner = std::function<int()>;

// The config source every simulating subcommand accepts.
struct ConfigOptions {
  std::string path;                    // empty: the embedded defaults
  std::vector<std::string> overrides;  // "KEY=VALUE", applied in order
};

// Adds the optional positional CONFIG and the repeatable --set KEY=VALUE to `app`.
void AddConfigOptions(CLI::App* app, ConfigOptions* options);

// Loads the config; on failure prints "tiltopt: error: ..." to `err` and returns false.
bool LoadConfigOrReport(const ConfigOptions& options, Config* config, std::ostream& err);

// Makes the output directory ready (io::PrepareOutputDir with `result_files`, or the
// simulate files when empty) and locks it for the rest of the process (io::OutputDirLock),
// then removes temporaries that interrupted runs left there. Returns kExitOk, or prints the
// reason and returns kExitBadInput (results exist and no --force, or another tiltopt is
// writing there) or kExitIoError (cannot create or lock it). In a distributed run
// (tiltopt/study/mpi_session.h) rank 0 decides and every rank returns its code; only rank 0
// writes results afterwards (IsRootProcess()).
int PrepareOutputDirOrReport(const std::string& dir, bool force,
                             const std::vector<std::string>& result_files, std::ostream& err);
// Ends the command's hold on its output directory (the lock of PrepareOutputDirOrReport):
// a run that wrote nothing there (interrupted before its results, or failed) leaves no lock
// file and no directory it created (io::OutputDirLock::ReleaseAndTidy).
void ReleaseOutputDir();

// A whole number >= 0 written in at most `max_digits` digits (9 fit an int, 19 a uint64_t),
// else "expected EXPECTED, got 'TEXT'"; CLI11's own range check printed the largest double
// in full.
CLI::Validator Count(const std::string& expected, size_t max_digits = 9);
// --jobs N (0: one thread per core).
CLI::Validator JobsCount();
// A positive finite number (e.g. --tolerance).
CLI::Validator PositiveFinite();

// The entries of a comma-separated list option's words ("1,2" "3": 1, 2, 3), each one
// checked: false with *error naming the option and the word when an entry is empty ("1,,2"
// is a typo, which CLI11's own `delimiter` drops silently), is not a T, or is not one of
// `allowed` (when given).
template <typename T>
bool SplitList(const std::string& option, const std::vector<std::string>& words,
               const std::vector<std::string>& allowed, std::vector<T>* entries,
               std::string* error) {
  entries->clear();
  for (const std::string& word : words) {
    // Every comma separates two entries ("1," has an empty second one).
    std::vector<std::string> split(1);
    for (const char c : word) {
      if (c == ',') {
        split.emplace_back();
      } else {
        split.back().push_back(c);
      }
    }
    for (const std::string& entry : split) {
      T value{};
      std::string why;
      if (entry.empty()) {
        why = "empty entry";
      } else if (!allowed.empty() &&
                 std::find(allowed.begin(), allowed.end(), entry) == allowed.end()) {
        why = "'" + entry + "' is not one of " + CLI::detail::join(allowed, ", ");
      } else if (!CLI::detail::lexical_cast(entry, value)) {
        why = "'" + entry + "' is not a number";
      }
      if (!why.empty()) {
        *error = option + ": " + why + " in '" + word + "'";
        return false;
      }
      entries->push_back(value);
    }
  }
  return true;
}

// Adds the comma-separated list option `name` (repeatable: the lists join) that fills
// *entries through SplitList, a usage error (exit 2) naming the option otherwise. Its
// default, shown in --help, is *entries as it is.
template <typename T>
CLI::Option* AddListOption(CLI::App* app, const std::string& name, std::vector<T>* entries,
                           const std::string& help, const std::vector<std::string>& allowed = {}) {
  std::ostringstream shown;
  for (size_t i = 0; i < entries->size(); ++i) shown << (i ? "," : "") << (*entries)[i];
  const std::string option = name.substr(0, name.find(','));
  return app
      ->add_option_function<std::vector<std::string>>(
          name,
          [entries, option, allowed](const std::vector<std::string>& words) {
            std::string error;
            if (!SplitList(option, words, allowed, entries, &error)) {
              throw CLI::ValidationError(error);
            }
          },
          help)
      ->type_name("LIST")
      ->default_str(shown.str());
}

// Records `written` as the results in `dir` (io::WriteResultManifest); a failure is a
// warning (the results themselves are written).
void RecordResults(const std::string& dir, const std::vector<std::string>& written);

// The result files a command writes into its output directory: which were written, whether
// every write succeeded, and, once all did, the removal of the files of an earlier run that
// this one did not rewrite (with --force, a stale plot or trajectory would pass for ours).
// `names` should come through io::WithEarlierResults.
class ResultLog {
 public:
  ResultLog(std::string dir, std::vector<std::string> names)
      : dir_(std::move(dir)), names_(std::move(names)) {}

  // A write of `name`; when it failed, prints `error` and the log is no longer ok.
  void Record(bool ok, const std::string& name, const std::string& error);
  // A plot is a convenience: failing to draw it prints a warning and never fails the
  // command; a skipped one (no gnuplot, a normal set-up) keeps its note for the summary.
  void RecordPlot(io::PlotStatus status, const std::string& name, const std::string& note);
  // If every write was ok: removes the files of `names` not written, and records the
  // written ones (RecordResults).
  void Finish() const;

  bool ok() const { return ok_; }
  bool written(const std::string& name) const { return written_.count(name) != 0; }
  std::string WrittenList() const;  // "a, b, c", in the order of `names`
  const std::string& plot_note() const { return plot_note_; }

 private:
  std::string dir_;
  std::vector<std::string> names_;
  std::set<std::string> written_;
  bool ok_ = true;
  std::string plot_note_;
};

// "tiltopt: error: MESSAGE" / "tiltopt: warning: MESSAGE" on `err`.
void PrintError(std::ostream& err, const std::string& message);
void PrintWarning(std::ostream& err, const std::string& message);

// %.*g formatting for the human-readable output.
std::string Fmt(double v, int precision = 6);

}  // namespace tiltopt::cli
