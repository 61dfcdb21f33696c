// Writing a run's output directory: summary.json, trajectory.csv, config.yaml, plot.png.
//
// Every file is written under a temporary name in the same directory and renamed into
// place, so a reader (or a crashed run) never sees a half-written file under its final
// name. nlohmann::json stays inside results.cc.
#pragma once

#include <Eigen/Core>
#include <array>
#include <complex>
#include <cstdio>
#include <string>
#include <vector>

#include "tiltopt/core/conditions.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/io/gnuplot.h"  // PlotStatus, FindGnuplot

namespace tiltopt::io {

// File names inside an output directory.
inline constexpr char kSummaryFile[] = "summary.json";
inline constexpr char kTrajectoryFile[] = "trajectory.csv";
inline constexpr char kConfigFile[] = "config.yaml";
inline constexpr char kPlotFile[] = "plot.png";
// All of the above: the files whose presence makes PrepareOutputDir() refuse.
std::vector<std::string> ResultFileNames();

// The project version written into results ("0.1.0" unless the build defines
// TILTOPT_VERSION for tiltopt_io).
const char* TiltoptVersion();

enum class OutputDirStatus {
  kReady,    // the directory exists and may be written
  kRefused,  // it holds results and force was not given (a usage problem)
  kFailed,   // it could not be created or inspected (an I/O problem)
};

// Makes `dir` ready for a run: refuses (unless `force`) when it already holds any result
// file, otherwise creates it with its parents. Fills *error unless kReady.
OutputDirStatus PrepareOutputDir(const std::string& dir, bool force, std::string* error);
// The same with the result files of another command (e.g. sweep.csv) in place of
// ResultFileNames().
OutputDirStatus PrepareOutputDir(const std::string& dir, bool force,
                                 const std::vector<std::string>& result_files, std::string* error);

// Temporary name for `final_path`, in the same directory (rename is then atomic):
// DIR/.NAME.tmp-PID.
std::string TempPathFor(const std::string& final_path);

// Whether `name` (a file name, no directory) is one of TempPathFor's temporaries.
bool IsTempFileName(const std::string& name);

// Removes every TempPathFor temporary in `dir` (left by an interrupted or killed run; call
// only while holding the OutputDirLock). Returns how many were removed.
int RemoveTempFiles(const std::string& dir);

// File name of the lock every writing command holds in its output directory.
inline constexpr char kLockFile[] = ".tiltopt.lock";

// An exclusive advisory lock (flock) on DIR/.tiltopt.lock, so that two commands never write
// into one directory at once: their results would mix. The kernel releases it when the
// process ends, however it ends; ReleaseAndTidy also removes the file.
class OutputDirLock {
 public:
  OutputDirLock() = default;
  ~OutputDirLock();
  OutputDirLock(const OutputDirLock&) = delete;
  OutputDirLock& operator=(const OutputDirLock&) = delete;

  // kReady when locked (or already locked by this object for `dir`); kRefused when another
  // process holds it; kFailed when the lock file cannot be created. Fills *error unless kReady.
  // A lock file that ReleaseAndTidy removed between our open and our flock is not a lock:
  // Acquire then locks the file now at the path.
  OutputDirStatus Acquire(const std::string& dir, std::string* error);
  void Release();
  // Removes the lock file and releases the lock; then removes, innermost first, those of
  // the directories in `created` (the ones made for this run) that are empty, so that a run
  // that wrote nothing (interrupted, or failed before its results) leaves the filesystem as
  // it found it.
  void ReleaseAndTidy(const std::vector<std::string>& created);

 private:
  int fd_ = -1;
  std::string dir_;
};

// A command's claim on its output directory, made the same way by the command line and the
// Python module: Claim refuses (unless `force`) a directory that holds any of
// `result_files` (empty: ResultFileNames()) before it makes anything, then makes the
// directory with its parents, locks it (OutputDirLock), checks again under the lock (results
// may have arrived in between) and removes the temporaries a killed run left. Release (or
// the destructor) drops the lock and removes the directories Claim made, if they are empty.
class OutputDirClaim {
 public:
  OutputDirClaim() = default;
  ~OutputDirClaim() { Release(); }
  OutputDirClaim(const OutputDirClaim&) = delete;
  OutputDirClaim& operator=(const OutputDirClaim&) = delete;

  OutputDirStatus Claim(const std::string& dir, bool force,
                        const std::vector<std::string>& result_files, std::string* error);
  void Release() { lock_.ReleaseAndTidy(created_); }

 private:
  OutputDirLock lock_;
  std::vector<std::string> created_;  // innermost first
};

// Writes `contents` to a temporary file next to `path`, flushes it to disk and renames it
// to `path`. On failure removes the temporary, leaves `path` as it was and fills *error.
bool WriteFileAtomic(const std::string& path, const std::string& contents, std::string* error);

// A CSV field as RFC 4180 wants it: quoted when it holds a separator, a quote or a line
// break, with quotes doubled.
std::string CsvField(const std::string& s);

// The numeric metrics of summary.json, in its order.
const std::vector<std::string>& SummaryMetricNames();

// The unit of a summary.json metric or sweep column ("sup_error" -> "m", "final_error_x" ->
// "m"); empty when unknown.
std::string MetricUnit(const std::string& metric);

// The value of a summary.json metric (final_error: the norm of the vector) or of one of
// final_error's components (final_error_x, _y, _z); false if the name is unknown.
bool SummaryMetricValue(const RunSummary& s, const std::string& metric, double* value);

// summary.json text (2-space indent, non-finite numbers as null, with a `units` object).
std::string SummaryToJson(const RunSummary& summary);
bool WriteSummary(const std::string& dir, const RunSummary& summary, std::string* error);

// After a run with --force: removes the `result_files` in `dir` that this run did not write
// (`written`), so that an earlier run's file (say, a plot) does not pass for this one's.
void RemoveStaleResults(const std::string& dir, const std::vector<std::string>& result_files,
                        const std::vector<std::string>& written);

// Every command that writes results records their names in DIR/kResultManifestFile (one per
// line), so that the next run into DIR knows the files of this one whose names it cannot
// derive (sweep_PARAM.csv of other parameters, best_SCENARIO.yaml of other scenarios): it
// refuses them without --force and removes them with it, and never touches a file of the
// user's that merely looks like one of ours.
inline constexpr char kResultManifestFile[] = ".tiltopt-results";
// The names the manifest in `dir` lists (plain file names only; anything else in it is
// ignored), empty without one.
std::vector<std::string> ReadResultManifest(const std::string& dir);
bool WriteResultManifest(const std::string& dir, const std::vector<std::string>& written,
                         std::string* error);
// `files` plus the results an earlier run recorded in `dir` (ReadResultManifest): its
// per-parameter, per-metric or per-scenario files (e.g. sweep_vehicle.mass.csv), which must
// not be overwritten, or left to pass for this run's, without force either.
std::vector<std::string> WithEarlierResults(const std::string& dir, std::vector<std::string> files);

// A config file at `path` (e.g. best.yaml): `header` (each line prefixed with "# ")
// followed by ConfigToYaml(config); WriteConfigYaml writes DIR/config.yaml.
bool WriteConfigYamlFile(const std::string& path, const Config& config, const std::string& header,
                         std::string* error);
bool WriteConfigYaml(const std::string& dir, const Config& config, const std::string& header,
                     std::string* error);

// Header line of trajectory.csv: comma-separated `name[unit]` columns.
std::string TrajectoryCsvHeader();

// One trajectory.csv row as numbers, in TrajectoryCsvHeader() order.
inline constexpr int kTrajectoryColumns = 34;
std::array<double, kTrajectoryColumns> TrajectoryRow(const TrajectorySample& sample);

// Streams trajectory.csv row by row (a long run is never buffered in memory) into a
// temporary file; Commit() renames it into place. A writer destroyed without Commit()
// removes its temporary, so a failed run leaves no partial trajectory behind.
class TrajectoryWriter {
 public:
  TrajectoryWriter() = default;
  ~TrajectoryWriter();
  TrajectoryWriter(const TrajectoryWriter&) = delete;
  TrajectoryWriter& operator=(const TrajectoryWriter&) = delete;

  // Opens DIR/.trajectory.csv.tmp-PID and writes the header.
  bool Open(const std::string& dir, std::string* error);
  // Appends one row. A write error is remembered and reported by Commit().
  void Append(const TrajectorySample& sample);
  // Flushes and closes the temporary file without renaming it (e.g. to plot from it).
  bool Close(std::string* error);
  // Closes (if open) and renames the temporary to DIR/trajectory.csv.
  bool Commit(std::string* error);
  // Closes (if open) and removes the temporary.
  void Discard();

  const std::string& temp_path() const { return temp_path_; }
  long rows() const { return rows_; }

 private:
  std::FILE* file_ = nullptr;
  std::string temp_path_;
  std::string final_path_;
  std::string write_error_;  // first write error, reported at Close()/Commit()
  long rows_ = 0;
  bool committed_ = false;
};

// Renders plot.png in `dir` from a trajectory CSV at `data_path` (TrajectoryCsvHeader()
// columns) with gnuplot, 1000x750, two panels: position errors, and attitude with the
// decoupler's roll/pitch references dashed. *note says what happened when not kWritten.
PlotStatus WritePlot(const std::string& dir, const std::string& data_path, const std::string& title,
                     std::string* note);

// Results of `tiltopt check`. Each failed condition, e.g. "(38) k1*k2 - k3 > 0 on roll" or
// "(20) invertibility on gait".
std::vector<std::string> FailedConditions(const CheckReport& report);
// Monic polynomial as text, highest power first: "s^3 + 60 s^2 + 1200 s + 8000".
std::string FormatPolynomial(const Eigen::VectorXd& coefficients);
// Pole as text: "-20", "-0.5+0.866i", "-0.5-0.866i".
std::string FormatPole(const std::complex<double>& pole);
// Poles as text, a conjugate pair shown once: "-20, -0.5±0.866i".
std::string FormatPoles(const std::vector<std::complex<double>>& poles);
// The report as a JSON object (2-space indent); non-finite numbers as null. `model` says the
// conditions are the controller's model's; `plant_differs` whether the simulated plant is
// another (config block plant:).
std::string CheckReportToJson(const CheckReport& report, bool plant_differs = false);

}  // namespace tiltopt::io
