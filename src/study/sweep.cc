#include "tiltopt/study/sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <limits>
#include <set>

#include "tiltopt/core/batch.h"
#include "tiltopt/core/plant_batch.h"
#include "tiltopt/core/simulation.h"
#include "tiltopt/io/config_io.h"
#include "tiltopt/io/results.h"

namespace tiltopt::study {
namespace {

constexpr long kMaxRangeValues = 100000;
// A grid is a product of lists, so it can explode; past this it is surely a typo.
constexpr double kMaxGridPoints = 1e6;

// Strict number parse: the whole text, finite.
bool ParseNumber(const std::string& text, double* value) {
  if (text.empty() || std::isspace(static_cast<unsigned char>(text.front()))) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) return false;
  *value = v;
  return true;
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

// Splits `spec` at the commas outside brackets, braces and quotes, so a flow vector such
// as [60,60,60] stays one value. Fails on unbalanced brackets or quotes.
bool SplitTopLevel(const std::string& spec, char separator, std::vector<std::string>* parts,
                   std::string* error) {
  parts->clear();
  std::string current;
  std::vector<char> closers;
  char quote = 0;
  for (char c : spec) {
    if (quote != 0) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '[' || c == '{') {
      closers.push_back(c == '[' ? ']' : '}');
    } else if (c == ']' || c == '}') {
      if (closers.empty() || closers.back() != c) {
        *error = std::string("unbalanced '") + c + "'";
        return false;
      }
      closers.pop_back();
    } else if (c == separator && closers.empty()) {
      parts->push_back(current);
      current.clear();
      continue;
    }
    current += c;
  }
  if (quote != 0) {
    *error = std::string("unterminated ") + quote + " quote";
    return false;
  }
  if (!closers.empty()) {
    *error = std::string("missing '") + closers.back() + "'";
    return false;
  }
  parts->push_back(current);
  return true;
}

// Range values as text: %.15g drops the binary noise of start + i * step
// (0.1 + 2 * 0.1 = 0.30000000000000004 becomes "0.3"), which is the decimal the user meant;
// the loader then parses that text like any --set value.
std::string RangeValueText(double v) {
  if (v == 0.0) v = 0.0;  // no "-0"
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  return buf;
}

bool ParseRange(const std::vector<std::string>& fields, std::vector<std::string>* values,
                std::string* error) {
  double start, step, stop;
  const char* names[] = {"START", "STEP", "STOP"};
  double* targets[] = {&start, &step, &stop};
  for (int i = 0; i < 3; ++i) {
    if (!ParseNumber(Trim(fields[i]), targets[i])) {
      *error = std::string("bad range: ") + names[i] + " '" + Trim(fields[i]) +
               "' is not a finite number (expected START:STEP:STOP, e.g. 0.5:0.5:6)";
      return false;
    }
  }
  if (step == 0.0) {
    *error = "bad range: the step must not be zero";
    return false;
  }
  if ((stop - start) * step < 0.0) {
    *error = std::string("bad range: the step ") + RangeValueText(step) + " leads away from " +
             RangeValueText(stop) +
             (step > 0 ? " (use a negative step)" : " (use a positive step)");
    return false;
  }
  // The stop counts as reached when within 1e-9 of a step of it, so decimal steps that are
  // not exact in binary (0.1) still include it.
  const double span = (stop - start) / step;
  if (span + 1.0 > static_cast<double>(kMaxRangeValues)) {
    *error = "bad range: more than " + std::to_string(kMaxRangeValues) + " values";
    return false;
  }
  const long last = static_cast<long>(std::floor(span + 1e-9));
  values->clear();
  for (long i = 0; i <= last; ++i) {
    const double v = (i == last && std::abs(span - last) <= 1e-9) ? stop : start + i * step;
    values->push_back(RangeValueText(v));
  }
  return true;
}

std::string CsvNumber(double v) {
  if (std::isnan(v)) return "nan";  // glibc would print "-nan" for a negative NaN
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

const std::vector<std::string>& MetricNames() { return io::SummaryMetricNames(); }

}  // namespace

bool ParseSweepParameter(const std::string& text, SweepParameter* out, std::string* error) {
  const size_t eq = text.find('=');
  if (eq == std::string::npos) {
    *error = "expected KEY=SPEC, got '" + text + "'";
    return false;
  }
  const std::string key = Trim(text.substr(0, eq));
  const std::string spec = Trim(text.substr(eq + 1));
  if (key.empty()) {
    *error = "empty key in '" + text + "' (expected KEY=SPEC)";
    return false;
  }
  auto fail = [&](const std::string& why) {
    *error = "key '" + key + "': " + why;
    return false;
  };
  if (spec.empty()) return fail("empty SPEC (expected a list a,b,c or a range START:STEP:STOP)");

  std::vector<std::string> items;
  std::string why;
  if (!SplitTopLevel(spec, ',', &items, &why)) return fail("bad SPEC '" + spec + "': " + why);
  SweepParameter param;
  param.key = key;
  if (items.size() == 1) {
    // A colon outside brackets makes it a range; none of the swept values (numbers, words,
    // flow vectors) contains one.
    std::vector<std::string> fields;
    SplitTopLevel(spec, ':', &fields, &why);
    if (fields.size() == 3) {
      if (!ParseRange(fields, &param.values, &why)) return fail(why + " in '" + spec + "'");
    } else if (fields.size() != 1) {
      return fail("bad range '" + spec + "': expected START:STEP:STOP, e.g. 0.5:0.5:6");
    } else {
      param.values.push_back(spec);
    }
  } else {
    for (const std::string& item : items) {
      const std::string value = Trim(item);
      if (value.empty()) return fail("empty value in the list '" + spec + "'");
      std::vector<std::string> fields;
      SplitTopLevel(value, ':', &fields, &why);
      if (fields.size() > 1) {
        return fail("a list cannot hold a range ('" + value + "' in '" + spec + "')");
      }
      param.values.push_back(value);
    }
  }
  *out = std::move(param);
  return true;
}

bool ExpandSweep(const std::string& config_path, const std::vector<std::string>& overrides,
                 const std::vector<SweepParameter>& parameters, std::vector<SweepPoint>* points,
                 io::ConfigError* error) {
  // The file is read once; every point reloads the same text, so all points share one
  // base whatever happens to the file meanwhile.
  std::string text;
  std::string source = "<defaults>";
  if (!config_path.empty()) {
    source = config_path;
    std::string message;
    if (!io::ReadInputFile(config_path, "config", &text, &message)) {
      *error = {config_path, 0, "", message};
      return false;
    }
  }

  double total = 1.0;
  std::set<std::string> seen;
  for (const SweepParameter& p : parameters) {
    if (!seen.insert(p.key).second) {
      *error = {"--param", 0, p.key, "swept twice; give all its values in one --param"};
      return false;
    }
    if (p.values.empty()) {
      *error = {"--param", 0, p.key, "no values to sweep"};
      return false;
    }
    total *= static_cast<double>(p.values.size());
  }
  if (total > kMaxGridPoints) {
    *error = {"--param", 0, "",
              "the grid has " + RangeValueText(total) + " points, more than " +
                  RangeValueText(kMaxGridPoints)};
    return false;
  }

  const size_t n = static_cast<size_t>(total);
  std::vector<SweepPoint> result(n);
  for (size_t i = 0; i < n; ++i) {
    // Row-major: the last parameter varies fastest.
    std::vector<std::string> values(parameters.size());
    size_t rest = i;
    for (size_t k = parameters.size(); k-- > 0;) {
      values[k] = parameters[k].values[rest % parameters[k].values.size()];
      rest /= parameters[k].values.size();
    }
    std::vector<std::string> point_overrides = overrides;
    for (size_t k = 0; k < parameters.size(); ++k) {
      point_overrides.push_back(parameters[k].key + "=" + values[k]);
    }
    if (!io::LoadConfigFromString(text, source, point_overrides, &result[i].config, error)) {
      // The same key and value may be fine in other points (e.g. sim.settle_time against a
      // swept sim.duration), so say which point it is.
      std::string point;
      for (size_t k = 0; k < parameters.size(); ++k) {
        point += (k > 0 ? ", " : "") + parameters[k].key + "=" + values[k];
      }
      error->message += " (sweep point " + point + ")";
      return false;
    }
    result[i].values = std::move(values);
  }
  *points = std::move(result);
  return true;
}

std::string DescribeSweepError(const io::ConfigError& error,
                               const std::vector<SweepParameter>& parameters) {
  io::ConfigError e = error;
  if (e.file == "--set") {
    for (const SweepParameter& p : parameters) {
      const std::string& k = e.key;
      if (k == p.key || k.rfind(p.key + ".", 0) == 0 || k.rfind(p.key + "[", 0) == 0 ||
          p.key.rfind(k + "[", 0) == 0) {
        e.file = "--param";
        break;
      }
    }
  }
  return e.ToString();
}

namespace {

// The summary of a point whose run threw (not expected: faults are statuses); one bad point
// must not end the sweep.
RunSummary ExceptionSummary(const std::exception& e) {
  RunSummary s;
  s.status = RunStatus::kDiverged;
  s.cause = std::string("exception: ") + e.what();
  return s;
}

// A point's config as text with its plant reset: equal for two points whose configs differ
// in their plants alone.
std::string WithoutPlant(Config c) {
  c.plant = PlantConfig();
  return io::ConfigToYaml(c);
}

// Whether the points may fly in lockstep batches of sampled plants (RunSampledPlants): rk4,
// and every point's config the first one's but for its plant (every swept key a plant.* key).
bool PlantsOnly(const std::vector<SweepPoint>& points) {
  if (points.empty()) return false;
  const Config& first = points[0].config;
  if (ParseIntegratorType(first.sim.integrator) != IntegratorType::kRk4) return false;
  const std::string text = WithoutPlant(first);
  for (const SweepPoint& p : points) {
    if (WithoutPlant(p.config) != text) return false;
  }
  return true;
}

// The summaries of points [first, last), their plants in lockstep on the first one's config.
std::vector<RunSummary> RunPlantGroup(const std::vector<SweepPoint>& points, int first, int last,
                                      const std::atomic<bool>* stop) {
  std::vector<PlantConfig> plants;
  for (int i = first; i < last; ++i) plants.push_back(points[i].config.plant);
  std::vector<RunSummary> out;
  try {
    for (const RunResult<double>& r : RunSampledPlants(points[first].config, plants, stop)) {
      out.push_back(SummaryOf(r));
    }
  } catch (const std::exception& e) {
    out.assign(last - first, ExceptionSummary(e));
  }
  return out;
}

}  // namespace

void RunSweep(std::vector<SweepPoint>* points, int jobs,
              const std::function<void(int done, int failed)>& on_done,
              const std::atomic<bool>* stop, bool lockstep) {
  const int n = static_cast<int>(points->size());
  const auto counting = CountingFailures<RunSummary>(
      on_done, [](const RunSummary& s) { return s.status != RunStatus::kOk; });
  const std::vector<RunSummary> summaries =
      lockstep && PlantsOnly(*points) ? RunBatchInGroups<RunSummary>(
                                            n, kPlantLanes, jobs,
                                            [points, stop](int first, int last) {
                                              return RunPlantGroup(*points, first, last, stop);
                                            },
                                            counting)
                                      : RunBatch<RunSummary>(
                                            n, jobs,
                                            [points, stop](int i) {
                                              Config config = (*points)[i].config;
                                              config.output.trajectory = false;
                                              try {
                                                return Simulate(config, nullptr, stop);
                                              } catch (const std::exception& e) {
                                                return ExceptionSummary(e);
                                              }
                                            },
                                            counting);
  for (size_t i = 0; i < points->size(); ++i) (*points)[i].summary = summaries[i];
}

std::vector<std::string> SweepMetricNames() { return MetricNames(); }

std::vector<std::string> DefaultSweepMetrics() {
  std::vector<std::string> out;
  for (const std::string& name : MetricNames()) {
    if (name != "wall_time_s") out.push_back(name);
  }
  return out;
}

bool SweepMetricValue(const RunSummary& s, const std::string& column, double* value) {
  // final_error is a name of three columns, not one.
  return column != "final_error" && io::SummaryMetricValue(s, column, value);
}

std::vector<std::string> SweepMetricColumns(const std::vector<std::string>& metrics) {
  std::vector<std::string> columns;
  for (const std::string& m : metrics) {
    if (m == "final_error") {
      for (const char* axis : {"_x", "_y", "_z"}) columns.push_back(m + axis);
    } else {
      columns.push_back(m);
    }
  }
  return columns;
}

bool IsSweepMetric(const std::string& name) {
  double unused;
  return std::count(MetricNames().begin(), MetricNames().end(), name) > 0 ||
         SweepMetricValue(RunSummary{}, name, &unused);
}

namespace {

// The tracking metrics, integrated or maximized over [settle_time, t_end]: for a run that
// did not end ok they describe a shorter window (none at all before settle_time, where they
// read 0) and would rank a crash as a perfect score, so its row holds nan for them. The
// others (t_end, margins, maxima) still say how and when it failed.
bool IsTrackingColumn(const std::string& column) {
  for (const char* m : {"sup_error", "soft_sup_error", "ise", "iae", "effort", "final_error_x",
                        "final_error_y", "final_error_z"}) {
    if (column == m) return true;
  }
  return false;
}

}  // namespace

std::string SweepCsv(const std::vector<SweepParameter>& parameters,
                     const std::vector<SweepPoint>& points,
                     const std::vector<std::string>& metrics) {
  const std::vector<std::string> columns = SweepMetricColumns(metrics);
  std::string csv;
  for (const SweepParameter& p : parameters) csv += io::CsvField(p.key) + ",";
  csv += "status";
  for (const std::string& c : columns) csv += "," + io::CsvField(c);
  csv += "\n";
  for (const SweepPoint& point : points) {
    for (const std::string& v : point.values) csv += io::CsvField(v) + ",";
    csv += RunStatusName(point.summary.status);
    for (const std::string& c : columns) {
      double v = std::numeric_limits<double>::quiet_NaN();
      const bool ok = point.summary.status == RunStatus::kOk;
      if (ok || !IsTrackingColumn(c)) SweepMetricValue(point.summary, c, &v);
      csv += "," + CsvNumber(v);
    }
    csv += "\n";
  }
  return csv;
}

}  // namespace tiltopt::study
