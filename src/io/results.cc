#include "tiltopt/io/results.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tiltopt/io/config_io.h"

#ifndef TILTOPT_VERSION
#define TILTOPT_VERSION "0.1.0"
#endif

namespace tiltopt::io {
namespace {

namespace fs = std::filesystem;
// ordered_json keeps keys in the order written, so summary.json reads top-down like the
// RunSummary struct instead of alphabetically.
using Json = nlohmann::ordered_json;

// JSON has no NaN or infinity: a non-finite metric (e.g. a diverged run's ise) is null.
Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

template <class Vector>
Json NumArray(const Vector& v) {
  Json a = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(Num(v[i]));
  return a;
}

std::string Errno() { return std::strerror(errno); }

// Writes all of `data` to `fd`, retrying short writes and EINTR.
bool WriteAll(int fd, const char* data, size_t size) {
  while (size > 0) {
    ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}

std::string FormatNumber(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  // "-0" reads as a sign error in a pole list.
  if (std::strcmp(buf, "-0") == 0) return "0";
  return buf;
}

}  // namespace

std::vector<std::string> ResultFileNames() {
  return {kSummaryFile, kTrajectoryFile, kConfigFile, kPlotFile};
}

const char* TiltoptVersion() { return TILTOPT_VERSION; }

OutputDirStatus PrepareOutputDir(const std::string& dir, bool force, std::string* error) {
  return PrepareOutputDir(dir, force, ResultFileNames(), error);
}

OutputDirStatus PrepareOutputDir(const std::string& dir, bool force,
                                 const std::vector<std::string>& result_files, std::string* error) {
  if (dir.empty()) {
    *error = "the output directory must not be empty";
    return OutputDirStatus::kRefused;
  }
  std::error_code ec;
  const fs::path path(dir);
  const fs::file_status st = fs::status(path, ec);
  if (ec == std::errc::not_a_directory) {  // a usage problem, as a file at DIR itself is
    fs::path file = path.parent_path();
    while (!file.parent_path().empty() && !fs::exists(file, ec)) {
      file = file.parent_path();
    }
    *error = "output path " + dir + " lies under " + file.string() + ", which is not a directory";
    return OutputDirStatus::kRefused;
  }
  if (ec && ec != std::errc::no_such_file_or_directory) {
    *error = "cannot inspect output directory " + dir + ": " + ec.message();
    return OutputDirStatus::kFailed;
  }
  if (fs::exists(st)) {
    if (!fs::is_directory(st)) {
      *error = "output path " + dir + " exists and is not a directory";
      return OutputDirStatus::kRefused;
    }
    std::string found;
    for (const std::string& name : result_files) {
      if (fs::exists(fs::symlink_status(path / name, ec))) {
        found += (found.empty() ? "" : ", ") + name;
      }
    }
    if (!found.empty() && !force) {
      *error = "results exist in " + dir + " (" + found + "); pass --force to overwrite";
      return OutputDirStatus::kRefused;
    }
    return OutputDirStatus::kReady;
  }
  fs::create_directories(path, ec);
  if (ec) {
    *error = "cannot create output directory " + dir + ": " + ec.message();
    return OutputDirStatus::kFailed;
  }
  return OutputDirStatus::kReady;
}

std::string TempPathFor(const std::string& final_path) {
  const fs::path p(final_path);
  const std::string name =
      "." + p.filename().string() + ".tmp-" + std::to_string(static_cast<long>(::getpid()));
  return (p.parent_path() / name).string();
}

bool IsTempFileName(const std::string& name) {
  // ".NAME.tmp-PID"
  const size_t tag = name.rfind(".tmp-");
  if (name.size() < 2 || name[0] != '.' || tag == std::string::npos || tag == 0) return false;
  const std::string pid = name.substr(tag + 5);
  return !pid.empty() && pid.find_first_not_of("0123456789") == std::string::npos;
}

int RemoveTempFiles(const std::string& dir) {
  int removed = 0;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    std::error_code type_ec;
    if (!e.is_regular_file(type_ec) || !IsTempFileName(e.path().filename().string())) continue;
    if (fs::remove(e.path(), type_ec)) ++removed;
  }
  return removed;
}

OutputDirLock::~OutputDirLock() { Release(); }

void OutputDirLock::Release() {
  if (fd_ >= 0) ::close(fd_);  // closing the descriptor releases the flock
  fd_ = -1;
  dir_.clear();
}

void OutputDirLock::ReleaseAndTidy(const std::vector<std::string>& created) {
  if (fd_ < 0) return;
  std::error_code ec;
  // Unlinked while still held, so that no other process locks the file we remove (Acquire
  // checks that the file it locked is still the one at the path).
  fs::remove(fs::path(dir_) / kLockFile, ec);
  Release();
  for (const std::string& made : created) {
    if (!fs::is_empty(made, ec) || ec || !fs::remove(made, ec)) break;
  }
}

namespace {

// `dir` and those of its parents that do not exist yet, innermost first.
std::vector<std::string> MissingDirs(const std::string& dir) {
  std::vector<std::string> missing;
  std::error_code ec;
  for (fs::path p = fs::path(dir).lexically_normal(); !p.empty() && !fs::exists(p, ec) && !ec;
       p = p.parent_path()) {
    missing.push_back(p.string());
    if (p == p.parent_path()) break;
  }
  return missing;
}

}  // namespace

OutputDirStatus OutputDirClaim::Claim(const std::string& dir, bool force,
                                      const std::vector<std::string>& result_files,
                                      std::string* error) {
  const auto prepare = [&] {
    return result_files.empty() ? PrepareOutputDir(dir, force, error)
                                : PrepareOutputDir(dir, force, result_files, error);
  };
  const std::vector<std::string> missing = MissingDirs(dir);
  // Refused before the lock file is made, so that a refusal writes nothing; checked again
  // under the lock, since results may have arrived in between.
  OutputDirStatus status = prepare();
  if (status == OutputDirStatus::kReady) created_ = missing;
  if (status == OutputDirStatus::kReady) status = lock_.Acquire(dir, error);
  if (status == OutputDirStatus::kReady) status = prepare();
  // Under the lock no other tiltopt writes here: any temporary is a leftover.
  if (status == OutputDirStatus::kReady) RemoveTempFiles(dir);
  return status;
}

namespace {

// Whether `fd` is the file now at `path` (not one that ReleaseAndTidy unlinked after we
// opened it).
bool IsFileAt(int fd, const std::string& path) {
  struct stat held {
  }, at_path{};
  return ::fstat(fd, &held) == 0 && ::stat(path.c_str(), &at_path) == 0 &&
         held.st_dev == at_path.st_dev && held.st_ino == at_path.st_ino;
}

// Opens and flocks the lock file at `path`: the descriptor, or -1 with *status and *error.
int OpenAndLock(const std::string& path, const std::string& dir, OutputDirStatus* status,
                std::string* error) {
  *status = OutputDirStatus::kFailed;
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    *error = "cannot create the lock file " + path + ": " + Errno();
    return -1;
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) == 0) {
    *status = OutputDirStatus::kReady;
    return fd;
  }
  const bool busy = errno == EWOULDBLOCK;
  const std::string why = Errno();
  char pid[32] = {};
  const ssize_t n = ::pread(fd, pid, sizeof pid - 1, 0);
  ::close(fd);
  if (!busy) {
    *error = "cannot lock " + path + ": " + why;
    return -1;
  }
  std::string holder = n > 0 ? std::string(pid, static_cast<size_t>(n)) : "";
  holder = holder.substr(0, holder.find_first_not_of("0123456789"));
  *error = "another tiltopt" + (holder.empty() ? "" : " (pid " + holder + ")") +
           " is writing results to " + dir +
           "; wait for it to finish or choose another --out (lock: " + path + ")";
  *status = OutputDirStatus::kRefused;
  return -1;
}

}  // namespace

OutputDirStatus OutputDirLock::Acquire(const std::string& dir, std::string* error) {
  if (fd_ >= 0 && dir_ == dir) return OutputDirStatus::kReady;
  Release();
  const std::string path = (fs::path(dir) / kLockFile).string();
  OutputDirStatus status = OutputDirStatus::kFailed;
  int fd = -1;
  // One retry suffices unless runs keep tidying their lock files away in between.
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    fd = OpenAndLock(path, dir, &status, error);
    if (fd < 0) return status;
    if (!IsFileAt(fd, path)) {
      ::close(fd);
      fd = -1;
    }
  }
  if (fd < 0) {
    *error = "the lock file " + path + " keeps being removed by other runs; try again";
    return OutputDirStatus::kFailed;
  }
  // Who holds it, for the refusal above; a failure to write it costs only that.
  const std::string pid = std::to_string(static_cast<long>(::getpid())) + "\n";
  if (::ftruncate(fd, 0) == 0) {
    [[maybe_unused]] const ssize_t written = ::pwrite(fd, pid.data(), pid.size(), 0);
  }
  fd_ = fd;
  dir_ = dir;
  return OutputDirStatus::kReady;
}

bool WriteFileAtomic(const std::string& path, const std::string& contents, std::string* error) {
  const std::string tmp = TempPathFor(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    *error = "cannot write " + path + ": " + Errno();
    return false;
  }
  // fsync before rename: otherwise a crash can leave the new name pointing at an empty file.
  bool ok = WriteAll(fd, contents.data(), contents.size()) && ::fsync(fd) == 0;
  std::string why = ok ? "" : Errno();
  if (::close(fd) != 0 && ok) {
    ok = false;
    why = Errno();
  }
  if (ok && std::rename(tmp.c_str(), path.c_str()) != 0) {
    ok = false;
    why = Errno();
  }
  if (!ok) {
    std::remove(tmp.c_str());
    *error = "cannot write " + path + ": " + why;
  }
  return ok;
}

namespace {
// Every numeric metric of summary.json: its name, unit and value, in the file's order (the
// one list that the file, the sweep's columns and the sensitivity report read).
struct SummaryField {
  const char* name;
  const char* unit;
  double (*get)(const RunSummary&);
};
constexpr SummaryField kSummaryFields[] = {
    {"t_end", "s", [](const RunSummary& s) { return s.t_end; }},
    {"final_error", "m", [](const RunSummary& s) { return s.final_error.norm(); }},
    {"sup_error", "m", [](const RunSummary& s) { return s.sup_error; }},
    {"soft_sup_error", "m", [](const RunSummary& s) { return s.soft_sup_error; }},
    {"ise", "m^2 s", [](const RunSummary& s) { return s.ise; }},
    {"iae", "m s", [](const RunSummary& s) { return s.iae; }},
    {"effort", "rad^2/s^3", [](const RunSummary& s) { return s.effort; }},
    {"min_decoupling_margin", "-", [](const RunSummary& s) { return s.min_decoupling_margin; }},
    {"max_rotor_speed", "rad/s", [](const RunSummary& s) { return s.max_rotor_speed; }},
    {"max_attitude", "rad", [](const RunSummary& s) { return s.max_attitude; }},
    {"max_tilt_rate", "rad/s", [](const RunSummary& s) { return s.max_tilt_rate; }},
    {"rotor_saturation_time", "s", [](const RunSummary& s) { return s.rotor_saturation_time; }},
    {"max_rotor_acceleration", "rad/s^2",
     [](const RunSummary& s) { return s.max_rotor_acceleration; }},
    {"wall_time_s", "s", [](const RunSummary& s) { return s.wall_time_s; }},
    {"rhs_evaluations", "count",
     [](const RunSummary& s) { return static_cast<double>(s.rhs_evaluations); }},
    {"steps", "count", [](const RunSummary& s) { return static_cast<double>(s.steps); }},
    {"rejected_steps", "count",
     [](const RunSummary& s) { return static_cast<double>(s.rejected_steps); }},
};
}  // namespace

std::string SummaryToJson(const RunSummary& s) {
  Json j;
  j["status"] = RunStatusName(s.status);
  j["cause"] = s.cause;
  for (const SummaryField& f : kSummaryFields) {
    if (std::string(f.unit) == "count") {
      j[f.name] = static_cast<long>(f.get(s));
    } else if (std::string(f.name) == "final_error") {
      j[f.name] = NumArray(s.final_error);
    } else {
      j[f.name] = Num(f.get(s));
    }
  }
  j["trajectory_truncated"] = s.trajectory_truncated;
  Json units = Json::object();
  for (const std::string& key : SummaryMetricNames()) units[key] = MetricUnit(key);
  j["units"] = units;
  j["tiltopt_version"] = TiltoptVersion();
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

const std::vector<std::string>& SummaryMetricNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const SummaryField& f : kSummaryFields) n.push_back(f.name);
    return n;
  }();
  return names;
}

std::string MetricUnit(const std::string& metric) {
  // final_error_x etc. are columns of final_error.
  const std::string base = metric.rfind("final_error", 0) == 0 ? "final_error" : metric;
  for (const SummaryField& f : kSummaryFields) {
    if (base == f.name) return f.unit;
  }
  return "";
}

bool SummaryMetricValue(const RunSummary& s, const std::string& metric, double* value) {
  for (int axis = 0; axis < 3; ++axis) {
    if (metric == std::string("final_error_") + "xyz"[axis]) {
      *value = s.final_error[axis];
      return true;
    }
  }
  for (const SummaryField& f : kSummaryFields) {
    if (metric == f.name) {
      *value = f.get(s);
      return true;
    }
  }
  return false;
}

bool WriteSummary(const std::string& dir, const RunSummary& summary, std::string* error) {
  return WriteFileAtomic((fs::path(dir) / kSummaryFile).string(), SummaryToJson(summary), error);
}

void RemoveStaleResults(const std::string& dir, const std::vector<std::string>& result_files,
                        const std::vector<std::string>& written) {
  for (const std::string& name : result_files) {
    if (std::find(written.begin(), written.end(), name) == written.end()) {
      std::error_code ec;
      fs::remove(fs::path(dir) / name, ec);
    }
  }
}

std::vector<std::string> ReadResultManifest(const std::string& dir) {
  std::ifstream lines(fs::path(dir) / kResultManifestFile);
  std::vector<std::string> names;
  for (std::string name; std::getline(lines, name);) {
    // A name of this directory's own: no path, no hidden file (the lock, temporaries).
    const bool plain = !name.empty() && name[0] != '.' && name.find('/') == std::string::npos;
    if (plain && std::find(names.begin(), names.end(), name) == names.end()) {
      names.push_back(name);
    }
  }
  return names;
}

bool WriteResultManifest(const std::string& dir, const std::vector<std::string>& written,
                         std::string* error) {
  std::string text;
  for (const std::string& name : written) text += name + "\n";
  return WriteFileAtomic((fs::path(dir) / kResultManifestFile).string(), text, error);
}

std::vector<std::string> WithEarlierResults(const std::string& dir,
                                            std::vector<std::string> files) {
  for (const std::string& name : ReadResultManifest(dir)) {
    if (std::find(files.begin(), files.end(), name) == files.end()) files.push_back(name);
  }
  return files;
}

bool WriteConfigYamlFile(const std::string& path, const Config& config, const std::string& header,
                         std::string* error) {
  std::string text;
  std::istringstream lines(header);
  for (std::string line; std::getline(lines, line);) text += "# " + line + "\n";
  text += ConfigToYaml(config);
  if (!text.empty() && text.back() != '\n') text += '\n';
  return WriteFileAtomic(path, text, error);
}

bool WriteConfigYaml(const std::string& dir, const Config& config, const std::string& header,
                     std::string* error) {
  return WriteConfigYamlFile((fs::path(dir) / kConfigFile).string(), config, header, error);
}

std::string TrajectoryCsvHeader() {
  return "t[s],X[m],Y[m],Z[m],VX[m/s],VY[m/s],VZ[m/s],roll[rad],pitch[rad],yaw[rad],"
         "p[rad/s],q[rad/s],r[rad/s],varpi1[rad/s],varpi2[rad/s],varpi3[rad/s],varpi4[rad/s],"
         "alpha1[rad],alpha2[rad],alpha3[rad],alpha4[rad],X_r[m],Y_r[m],Z_r[m],"
         "e_X[m],e_Y[m],e_Z[m],roll_r[rad],pitch_r[rad],decoupling_margin[-],"
         "alpha_cmd1[rad],alpha_cmd2[rad],alpha_cmd3[rad],alpha_cmd4[rad]";
}

TrajectoryWriter::~TrajectoryWriter() {
  if (!committed_) Discard();
}

bool TrajectoryWriter::Open(const std::string& dir, std::string* error) {
  Discard();
  committed_ = false;
  rows_ = 0;
  write_error_.clear();
  final_path_ = (fs::path(dir) / kTrajectoryFile).string();
  temp_path_ = TempPathFor(final_path_);
  file_ = std::fopen(temp_path_.c_str(), "w");
  if (file_ == nullptr) {
    *error = "cannot write " + final_path_ + ": " + Errno();
    return false;
  }
  if (std::fprintf(file_, "%s\n", TrajectoryCsvHeader().c_str()) < 0) {
    write_error_ = Errno();
  }
  return true;
}

std::array<double, kTrajectoryColumns> TrajectoryRow(const TrajectorySample& s) {
  std::array<double, kTrajectoryColumns> v;
  int n = 0;
  v[n++] = s.t;
  for (int i = 0; i < 3; ++i) v[n++] = s.position[i];
  for (int i = 0; i < 3; ++i) v[n++] = s.velocity[i];
  for (int i = 0; i < 3; ++i) v[n++] = s.attitude[i];
  for (int i = 0; i < 3; ++i) v[n++] = s.omega_B[i];
  for (int i = 0; i < 4; ++i) v[n++] = s.rotor_speed[i];
  for (int i = 0; i < 4; ++i) v[n++] = s.tilt[i];
  for (int i = 0; i < 3; ++i) v[n++] = s.reference[i];
  for (int i = 0; i < 3; ++i) v[n++] = s.error[i];
  for (int i = 0; i < 2; ++i) v[n++] = s.attitude_reference[i];
  v[n++] = s.decoupling_margin;
  for (int i = 0; i < 4; ++i) v[n++] = s.tilt_command[i];
  return v;
}

void TrajectoryWriter::Append(const TrajectorySample& s) {
  if (file_ == nullptr || !write_error_.empty()) return;
  const std::array<double, kTrajectoryColumns> v = TrajectoryRow(s);
  char line[kTrajectoryColumns * 24];
  int len = 0;
  for (int i = 0; i < kTrajectoryColumns; ++i) {
    len += std::snprintf(line + len, sizeof line - len, i == 0 ? "%.10g" : ",%.10g", v[i]);
  }
  line[len++] = '\n';
  if (std::fwrite(line, 1, len, file_) != static_cast<size_t>(len)) {
    write_error_ = Errno();
    return;
  }
  ++rows_;
}

bool TrajectoryWriter::Close(std::string* error) {
  if (file_ != nullptr) {
    if (std::fflush(file_) != 0 || ::fsync(fileno(file_)) != 0) {
      if (write_error_.empty()) write_error_ = Errno();
    }
    if (std::fclose(file_) != 0 && write_error_.empty()) write_error_ = Errno();
    file_ = nullptr;
  }
  if (!write_error_.empty()) {
    *error = "cannot write " + final_path_ + ": " + write_error_;
    return false;
  }
  return true;
}

bool TrajectoryWriter::Commit(std::string* error) {
  if (temp_path_.empty()) {
    *error = "trajectory writer was never opened";
    return false;
  }
  if (!Close(error)) {
    Discard();
    return false;
  }
  if (std::rename(temp_path_.c_str(), final_path_.c_str()) != 0) {
    *error = "cannot write " + final_path_ + ": " + Errno();
    Discard();
    return false;
  }
  committed_ = true;
  return true;
}

void TrajectoryWriter::Discard() {
  if (file_ != nullptr) {
    std::fclose(file_);
    file_ = nullptr;
  }
  if (!temp_path_.empty() && !committed_) std::remove(temp_path_.c_str());
}

std::string FindGnuplot() {
  const char* path_env = std::getenv("PATH");
  if (path_env == nullptr) return "";
  std::istringstream dirs(path_env);
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) dir = ".";  // POSIX: an empty PATH entry is the current directory
    const std::string candidate = (fs::path(dir) / "gnuplot").string();
    struct stat st;
    if (::stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) &&
        ::access(candidate.c_str(), X_OK) == 0) {
      return fs::absolute(candidate).string();
    }
  }
  return "";
}

PlotStatus WritePlot(const std::string& dir, const std::string& data_path, const std::string& title,
                     std::string* note) {
  // Column numbers follow TrajectoryCsvHeader(): 1 t, 8-10 roll/pitch/yaw, 25-27 e_X/e_Y/e_Z,
  // 28-29 roll_r/pitch_r. noenhanced: keep the underscores in e_X, roll_r literal.
  const std::string data = GnuplotQuote(data_path);
  std::ostringstream gp;
  gp << "set datafile separator ','\n"
        "set multiplot layout 2,1 title "
     << GnuplotQuote(title) << "\n"
     << "set grid\n"
        "set key outside right\n"
        // Fixed margins so both panels share one time axis despite different key widths.
        "set lmargin at screen 0.09\n"
        "set rmargin at screen 0.84\n"
        "set xlabel 't [s]'\n"
        "set ylabel 'position error [m]'\n"
     << "plot " << data << " skip 1 using 1:25 with lines lw 1.5 title 'e_X', \\\n"
     << "     " << data << " skip 1 using 1:26 with lines lw 1.5 title 'e_Y', \\\n"
     << "     " << data << " skip 1 using 1:27 with lines lw 1.5 title 'e_Z'\n"
     << "set ylabel 'attitude [rad]'\n"
     << "plot " << data << " skip 1 using 1:8 with lines lw 1.5 lc 1 title 'roll', \\\n"
     << "     " << data << " skip 1 using 1:9 with lines lw 1.5 lc 2 title 'pitch', \\\n"
     << "     " << data << " skip 1 using 1:10 with lines lw 1.5 lc 3 title 'yaw', \\\n"
     << "     " << data << " skip 1 using 1:28 with lines lc 1 dt 2 title 'roll_r', \\\n"
     << "     " << data << " skip 1 using 1:29 with lines lc 2 dt 2 title 'pitch_r'\n"
     << "unset multiplot\n";
  return RenderGnuplot((fs::path(dir) / kPlotFile).string(), gp.str(), 1000, 750, note);
}

std::vector<std::string> FailedConditions(const CheckReport& report) {
  std::vector<std::string> failed;
  if (!report.invertibility.holds) failed.push_back("(20) invertibility");
  for (const AxisStability& axis : report.axes) {
    bool named = false;
    for (const RouthInequality& q : axis.inequalities) {
      if (!q.holds) {
        failed.push_back(q.name + " on " + axis.axis);
        named = true;
      }
    }
    // Defensive: an axis may be reported unstable without a failing inequality listed.
    if (!axis.holds && !named) failed.push_back("stability on " + axis.axis);
  }
  return failed;
}

std::string FormatPolynomial(const Eigen::VectorXd& c) {
  const Eigen::Index n = c.size() - 1;
  if (n < 0) return "";
  auto power = [](Eigen::Index k) -> std::string {
    if (k == 0) return "";
    if (k == 1) return "s";
    return "s^" + std::to_string(k);
  };
  std::string out;
  for (Eigen::Index i = 0; i <= n; ++i) {
    const double v = c[i];
    const Eigen::Index k = n - i;
    const std::string mag = FormatNumber(std::abs(v));
    if (i == 0) {
      // Leading term: "s^3" for a monic polynomial, "2 s^3" otherwise.
      if (k == 0) {
        out = FormatNumber(v);
      } else {
        out = (v == 1.0 ? "" : v == -1.0 ? "-" : FormatNumber(v) + " ") + power(k);
      }
      continue;
    }
    out += (v < 0 ? " - " : " + ") + mag + (k == 0 ? "" : " " + power(k));
  }
  return out;
}

std::string FormatPole(const std::complex<double>& p) {
  if (p.imag() == 0.0) return FormatNumber(p.real());
  return FormatNumber(p.real()) + (p.imag() < 0 ? "-" : "+") + FormatNumber(std::abs(p.imag())) +
         "i";
}

std::string FormatPoles(const std::vector<std::complex<double>>& poles) {
  std::vector<bool> used(poles.size(), false);
  std::string out;
  auto add = [&out](const std::string& s) { out += (out.empty() ? "" : ", ") + s; };
  for (size_t i = 0; i < poles.size(); ++i) {
    if (used[i]) continue;
    used[i] = true;
    const std::complex<double> p = poles[i];
    const double scale = std::max(1.0, std::abs(p));
    // A repeated root (the default gains put a triple pole at -20) comes out of the
    // eigen-solver split by ~eps^(1/3); an imaginary part below the 4 digits shown is that
    // noise, not an oscillation.
    if (std::abs(p.imag()) <= 1e-4 * scale) {
      add(FormatNumber(p.real()));
      continue;
    }
    // Pair with the conjugate, if present, and show "re±imi" once.
    size_t mate = poles.size();
    for (size_t j = i + 1; j < poles.size(); ++j) {
      if (!used[j] && std::abs(poles[j] - std::conj(p)) <= 1e-4 * scale) {
        mate = j;
        break;
      }
    }
    if (mate == poles.size()) {
      add(FormatPole(p));
    } else {
      used[mate] = true;
      // Likewise a real part that is rounding noise of a pole on the imaginary axis.
      const double re = std::abs(p.real()) <= 1e-4 * scale ? 0.0 : p.real();
      add(FormatNumber(re) + "\u00b1" + FormatNumber(std::abs(p.imag())) + "i");
    }
  }
  return out;
}

std::string CheckReportToJson(const CheckReport& report, bool plant_differs) {
  const InvertibilityReport& inv = report.invertibility;
  Json j;
  j["model"] = "controller (vehicle.*)";
  j["plant_differs"] = plant_differs;
  j["invertibility"] = {
      {"condition", "(20)"},
      {"min_normalized", Num(inv.min_normalized)},
      {"min_abs_value", Num(inv.min_abs_value)},
      {"value_at_min", Num(inv.value_at_min)},
      {"alpha_at_min", NumArray(inv.alpha_at_min)},
      {"rho_at_min", Num(inv.rho_at_min)},
      {"sign_change", inv.sign_change},
      {"samples", inv.samples},
      {"margin", Num(inv.margin)},
      {"holds", inv.holds},
  };
  Json axes = Json::array();
  for (const AxisStability& axis : report.axes) {
    Json poles = Json::array();
    for (const std::complex<double>& p : axis.poles) {
      poles.push_back({{"re", Num(p.real())}, {"im", Num(p.imag())}});
    }
    Json inequalities = Json::array();
    for (const RouthInequality& q : axis.inequalities) {
      inequalities.push_back({{"name", q.name}, {"value", Num(q.value)}, {"holds", q.holds}});
    }
    axes.push_back({
        {"axis", axis.axis},
        {"polynomial", FormatPolynomial(axis.coefficients)},
        {"coefficients", NumArray(axis.coefficients)},
        {"poles", poles},
        {"poles_text", FormatPoles(axis.poles)},
        {"inequalities", inequalities},
        {"holds", axis.holds},
    });
  }
  j["axes"] = axes;
  j["max_tilt_rate"] = Num(report.max_tilt_rate);  // the gait's, rad/s (null: a jump)
  j["all_hold"] = report.all_hold;
  j["failed"] = FailedConditions(report);
  j["tiltopt_version"] = TiltoptVersion();
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

}  // namespace tiltopt::io
