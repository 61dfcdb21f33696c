// Parameter sweeps over any config key: grid expansion, parallel runs, sweep.csv.
//
// A sweep point is the base config (a file or the embedded defaults) with the base
// `--set` overrides, then one `KEY=VALUE` override per swept parameter, loaded by the same
// strict loader as `tiltopt simulate`, so a swept key or value is checked exactly as a
// `--set` would be.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/io/config_io.h"
#include "tiltopt/io/results.h"

namespace tiltopt::study {

// One swept key and its values, each a YAML scalar or flow value as text.
struct SweepParameter {
  std::string key;                  // dot path, e.g. "gait.period" or "controller.attitude.k1[0]"
  std::vector<std::string> values;  // e.g. {"0.5", "1", "1.5"} or {"conventional", "modified"}
};

// Parses "KEY=SPEC". SPEC is a comma list ("0.5,1,2", "conventional,modified") or an
// inclusive numeric range "START:STEP:STOP" ("0.5:0.5:6" gives 0.5, 1, ..., 6; the stop is
// included when it is reached within 1e-9 of a step). Fails with a message on an empty key
// or SPEC, a zero or wrongly signed step, or a range of more than 100000 values.
bool ParseSweepParameter(const std::string& text, SweepParameter* out, std::string* error);

struct SweepPoint {
  std::vector<std::string> values;  // one per parameter, in parameter order
  Config config;                    // the resolved config of this point
  RunSummary summary;               // filled by RunSweep
};

// The full grid, in row-major order (the first parameter varies slowest). Loads and
// validates every point before anything runs; on the first bad point returns false with
// the loader's error (file "--set" / the config file, the key, the reason), its message
// ending with the point, e.g. " (sweep point gait.period=-1)". A key swept twice is an
// error with file "--param".
bool ExpandSweep(const std::string& config_path, const std::vector<std::string>& overrides,
                 const std::vector<SweepParameter>& parameters, std::vector<SweepPoint>* points,
                 io::ConfigError* error);

// ExpandSweep's error as text. A swept value the loader rejected is reported as the --param
// it came from (not "--set"), with the point, since the same key and value may be fine in
// other points of the grid.
std::string DescribeSweepError(const io::ConfigError& error,
                               const std::vector<SweepParameter>& parameters);

// Simulates every point on `jobs` threads (<= 0: all cores), without trajectory output.
// `on_done(done, failed)` is called after each point (serialized). Never throws; a diverged
// or singular point keeps its status in its summary. Raising *stop ends every run at once
// (status interrupted). With `lockstep`, points whose configs differ in their plants alone
// (every swept key a plant.* key) under rk4 fly in lockstep batches of kPlantLanes
// (RunSampledPlants, core/plant_batch.h): the same summaries bit for bit, but wall_time_s,
// which is zero for them (a lane has no time of its own; a sweep that reports it passes
// false).
void RunSweep(std::vector<SweepPoint>* points, int jobs,
              const std::function<void(int done, int failed)>& on_done = nullptr,
              const std::atomic<bool>* stop = nullptr, bool lockstep = true);

// Metric names a sweep can report, as in summary.json. "final_error" gives three columns
// final_error_x, final_error_y, final_error_z. The default set excludes wall_time_s, which
// differs between runs.
std::vector<std::string> SweepMetricNames();
std::vector<std::string> DefaultSweepMetrics();
// The value of one metric column (e.g. "sup_error", "final_error_x") of a summary; false if
// the column name is unknown.
bool SweepMetricValue(const RunSummary& s, const std::string& column, double* value);
// Expands metric names to CSV column names ("final_error" -> three columns).
std::vector<std::string> SweepMetricColumns(const std::vector<std::string>& metrics);
// True for a name of SweepMetricNames() or a single column of one (e.g. "final_error_x"),
// so that one component can be requested (and plotted) alone.
bool IsSweepMetric(const std::string& name);

// sweep.csv: header = parameter keys, "status", metric columns; one row per point in grid
// order; numbers printed with %.17g so the file is identical, byte for byte, for any
// number of jobs.
std::string SweepCsv(const std::vector<SweepParameter>& parameters,
                     const std::vector<SweepPoint>& points,
                     const std::vector<std::string>& metrics);

// The plot of one metric column: DIR/COLUMN.png.
std::string SweepPlotFile(const std::string& column);

// Renders DIR/COLUMN.png with gnuplot: the column against the first parameter (a numeric
// axis when all its values are numbers, else one categorical tic per value), one curve per
// combination of the other parameters' values ("k2=v, k3=w"). Points whose status is not ok
// are left out, and their number is given in the title. Data and script go to temporaries
// in DIR, removed afterwards. *note says what happened when not kWritten.
io::PlotStatus WriteSweepPlot(const std::string& dir, const std::vector<SweepParameter>& parameters,
                              const std::vector<SweepPoint>& points, const std::string& column,
                              std::string* note);

}  // namespace tiltopt::study
