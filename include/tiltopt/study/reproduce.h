// `tiltopt reproduce`: every experiment of sections 6-7 of the paper from configs/paper/,
// the paper's claims checked against the numbers, and the figures, CSVs and REPORT.md.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/io/config_io.h"

namespace tiltopt::study {

struct ReproduceOptions {
  std::string configs_dir = "configs/paper";
  // Gait periods of Figs. 8-9 and 13-14 [s]; the paper does not print them.
  std::vector<double> periods = {0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, 4.5, 5, 5.5, 6};
  std::vector<std::string> references = {"line", "circle"};  // which dynamic experiments
  std::vector<std::string> overrides;  // --set applied to every experiment (e.g. other gains)
  double series_interval = 0.05;       // s between rows of the error-over-time figures
  int jobs = 0;                        // <= 0: all cores
};

// The decouplers, in the order every per-decoupler array below uses: the paper's two
// (whose claims 1-6 are checked) and the exact decoupler (not in the paper: the modified
// decoupler's configs with controller.decoupler=exact; claim 7, docs/exact_decoupler.md).
inline constexpr int kNumDecouplers = 3;
inline constexpr int kPaperDecouplers = 2;
inline constexpr const char* kDecouplers[kNumDecouplers] = {"conventional", "modified", "exact"};

// One point of Fig. 4: A = conventional, B = modified (docs/conventions.md: the text swaps the
// labels), C = exact (paper values NaN: not in the paper).
struct Fig4Point {
  std::string label;  // A1..A5, B1..B5
  int decoupler = 0;  // index into kDecouplers
  double rho = 0.0;
  Eigen::Vector2d paper = Eigen::Vector2d::Zero();  // printed (e_X, e_Y) [m]
  RunSummary run;
};

// Errors over time of one gait on one reference, every decoupler (Figs. 5-7, 10-12).
struct ErrorSeries {
  std::string figure;                  // "fig5"
  std::string reference;               // line | circle
  std::string gait;                    // fixed | cat_trot_instant | cat_trot_continuous
  std::string config[kNumDecouplers];  // config file per decoupler
  std::vector<double> t[kNumDecouplers];
  std::vector<Eigen::Vector2d> error[kNumDecouplers];  // (e_X, e_Y) [m]
  RunSummary run[kNumDecouplers];
};

// Sup error after settling against the gait period (Figs. 8-9, 13-14).
struct PeriodSweep {
  std::string figure;  // "fig8"
  std::string reference;
  std::string gait;
  std::string config[kNumDecouplers];
  std::vector<double> periods;
  std::vector<RunSummary> run[kNumDecouplers];  // [decoupler][period]
};

// One claim of the paper, checked.
struct Claim {
  int number = 0;
  std::string text;       // the claim, as the paper makes it
  std::string criterion;  // what was tested
  bool holds = false;
  std::string evidence;  // the numbers behind the verdict (markdown)
};

struct Reproduction {
  ReproduceOptions options;
  std::vector<Fig4Point> fig4;
  std::vector<ErrorSeries> series;
  std::vector<PeriodSweep> sweeps;
  std::vector<Claim> claims;
  Config setpoint_config, line_config, circle_config;  // resolved, for the settings table
  int runs = 0;
  double wall_time_s = 0.0;
};

// Loads every config (errors: false and *error, before anything runs), runs all experiments
// in parallel and evaluates the claims. `on_done(done, total)` after each run (serialized).
bool Reproduce(const ReproduceOptions& options, Reproduction* out, io::ConfigError* error,
               const std::function<void(int done, int total)>& on_done = nullptr);

// The claims of section 7 (1-6, see README) on the paper's two decouplers, and claim 7 on
// what the exact decoupler changes, from the runs in `r`; claims whose experiments
// were not run (e.g. no circle) use what is there.
std::vector<Claim> EvaluateClaims(const Reproduction& r);

// Writes DIR/REPORT.md, a CSV per figure (fig4.csv, fig5.csv, ...) and, where gnuplot is
// installed, a PNG per figure. Files are written atomically. Returns false with *error on
// the first file that cannot be written; plot failures are collected in *warnings.
bool WriteReproduction(const Reproduction& r, const std::string& dir, std::string* error,
                       std::vector<std::string>* warnings);

}  // namespace tiltopt::study
