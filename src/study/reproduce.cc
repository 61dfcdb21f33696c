#include "tiltopt/study/reproduce.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tiltopt/core/batch.h"
#include "tiltopt/io/gnuplot.h"
#include "tiltopt/io/results.h"

namespace tiltopt::study {
namespace {

namespace fs = std::filesystem;

// "Little difference" between the decouplers at short periods (claim 4): a relative
// difference of the sup errors below this. Chosen before looking at the numbers.
constexpr double kLittleDifference = 0.10;
// "Zero error" at rho = 0 (claim 1) [m].
constexpr double kZeroError = 1e-6;

struct Fig4Spec {
  const char* label;
  int decoupler;
  const char* rho_text;  // as in the file name
  double rho, e_x, e_y;
};
// The printed values of Fig. 4.
constexpr Fig4Spec kFig4[] = {
    {"A1", 0, "0.65", 0.65, 3.35, -3.56},
    {"A2", 0, "0.325", 0.325, 1.61, -1.64},
    {"A3", 0, "0", 0.0, 0.0, 0.0},
    {"A4", 0, "-0.325", -0.325, -1.61, 1.64},
    {"A5", 0, "-0.65", -0.65, -3.35, 3.56},
    {"B1", 1, "0.65", 0.65, -0.38, 0.17},
    {"B2", 1, "0.325", 0.325, -0.04, 0.02},
    {"B3", 1, "0", 0.0, 0.0, 0.0},
    {"B4", 1, "-0.325", -0.325, 0.04, -0.02},
    {"B5", 1, "-0.65", -0.65, 0.38, -0.17},
    // Not in the paper (printed values NaN): the exact decoupler on the same setpoints.
    {"C1", 2, "0.65", 0.65, NAN, NAN},
    {"C2", 2, "0.325", 0.325, NAN, NAN},
    {"C3", 2, "0", 0.0, NAN, NAN},
    {"C4", 2, "-0.325", -0.325, NAN, NAN},
    {"C5", 2, "-0.65", -0.65, NAN, NAN},
};

struct GaitSpec {
  const char* file_part;  // in the config file names
  const char* gait;
};
constexpr GaitSpec kGaits[] = {{"fixed", "fixed"},
                               {"instant_T2", "cat_trot_instant"},
                               {"continuous_T2", "cat_trot_continuous"}};

std::string Num(double v, int precision = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", precision, v);
  return buf;
}

std::string Full(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// One simulation to run and where its result goes.
struct Job {
  Config config;
  RunSummary* summary = nullptr;
  std::vector<double>* t = nullptr;  // set: record (e_X, e_Y) over time
  std::vector<Eigen::Vector2d>* error = nullptr;
};

// What one Job computes, as it travels between ranks.
struct JobResult {
  RunSummary summary;
  std::vector<double> t;
  std::vector<Eigen::Vector2d> error;
};

void Transfer(Wire& w, JobResult& r) { w(r.summary)(r.t)(r.error); }

// The config file of decoupler d for an experiment: the exact decoupler has none of its own
// and flies the modified decoupler's (LoadExperiment switches the decoupler).
std::string ConfigFile(const std::string& stem, int d) {
  return stem + "_" + kDecouplers[d == 2 ? 1 : d] + ".yaml";
}

bool LoadExperiment(const ReproduceOptions& o, const std::string& file, int decoupler,
                    const std::vector<std::string>& extra, Config* config, io::ConfigError* error) {
  std::vector<std::string> overrides = o.overrides;
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  if (!io::LoadConfig((fs::path(o.configs_dir) / file).string(), overrides, config, error)) {
    return false;
  }
  config->controller.decoupler = kDecouplers[decoupler];
  return true;
}

double Planar(const Eigen::Vector3d& e) { return e.head<2>().norm(); }

bool AllOk(const std::vector<RunSummary>& runs) {
  return std::all_of(runs.begin(), runs.end(),
                     [](const RunSummary& s) { return s.status == RunStatus::kOk; });
}

std::string StatusOr(const RunSummary& s, double value) {
  return s.status == RunStatus::kOk ? Num(value) : std::string(RunStatusName(s.status));
}

// A claim with its number, the paper's words and the criterion it is judged by.
Claim NewClaim(int number, std::string text, std::string criterion) {
  Claim c;
  c.number = number;
  c.text = std::move(text);
  c.criterion = std::move(criterion);
  return c;
}

// 7 (not the paper's): what the exact decoupler changes against the modified one.
Claim ExactDecouplerClaim(const Reproduction& r) {
  Claim c = NewClaim(
      7,
      "Not in the paper: the exact decoupler (docs/exact_decoupler.md) removes the setpoint "
      "steady-state error for every rho and lowers the sup error of every flight over time "
      "below the modified decoupler's (Figs. 4-7, 10-12).",
      "planar error at t_end below " + Num(kZeroError) +
          " m at every rho of Fig. 4; sup error after settling, exact < modified, for each "
          "gait and reference at T = 2 s");
  c.holds = !r.fig4.empty();
  std::ostringstream ev;
  ev << "| experiment | modified [m] | exact [m] | exact / modified | verdict |\n"
        "|---|---|---|---|---|\n";
  for (const Fig4Point& p : r.fig4) {
    if (p.decoupler != 2) continue;
    double modified = NAN;
    for (const Fig4Point& b : r.fig4) {
      if (b.decoupler == 1 && b.rho == p.rho) modified = Planar(b.run.final_error);
    }
    const double exact = Planar(p.run.final_error);
    const bool ok = p.run.status == RunStatus::kOk && exact < kZeroError;
    c.holds = c.holds && ok;
    ev << "| setpoint, rho = " << Num(p.rho) << " (" << p.label << ") | " << Num(modified) << " | "
       << StatusOr(p.run, exact) << " | " << (modified > 0 ? Num(exact / modified, 2) : "-")
       << " | " << (ok ? "holds" : "does not hold") << " |\n";
  }
  for (const ErrorSeries& s : r.series) {
    const RunSummary &m = s.run[1], &e = s.run[2];
    const bool ok =
        m.status == RunStatus::kOk && e.status == RunStatus::kOk && e.sup_error < m.sup_error;
    c.holds = c.holds && ok;
    ev << "| " << s.reference << ", " << s.gait << " | " << StatusOr(m, m.sup_error) << " | "
       << StatusOr(e, e.sup_error) << " | "
       << (m.sup_error > 0 ? Num(e.sup_error / m.sup_error, 2) : "-") << " | "
       << (ok ? "holds" : "does not hold") << " |\n";
  }
  // Not part of the verdict: how the exact decoupler fares over the swept periods.
  int runs = 0, ok_runs = 0;
  std::string failed;
  for (const PeriodSweep& w : r.sweeps) {
    for (size_t k = 0; k < w.periods.size(); ++k) {
      const RunSummary& e = w.run[2][k];
      ++runs;
      if (e.status == RunStatus::kOk) {
        ++ok_runs;
      } else {
        failed += (failed.empty() ? "" : "; ") + w.reference + ", " + w.gait +
                  ", T = " + Num(w.periods[k]) + " s: " + RunStatusName(e.status) + " (" + e.cause +
                  ")";
      }
    }
  }
  if (runs > 0) {
    ev << "\nOver the swept periods (Figs. 8-9, 13-14), " << ok_runs << " of " << runs
       << " exact-decoupler runs end ok" << (failed.empty() ? "" : ": " + failed) << ".\n";
  }
  c.evidence = ev.str();
  return c;
}

// Claim 1: the setpoint steady state (Fig. 4).
Claim SetpointClaim(const Reproduction& r) {
  Claim c =
      NewClaim(1,
               "The modified decoupler reduces the setpoint steady-state error for every rho != 0, "
               "and both decouplers give zero error for rho = 0 (section 7.1, Fig. 4).",
               "planar error norm at t_end, modified < conventional for each rho != 0; below " +
                   Num(kZeroError) + " m for both at rho = 0");
  c.holds = !r.fig4.empty();
  std::ostringstream ev;
  ev << "| rho | conventional &#124;e&#124; [m] | modified &#124;e&#124; [m] | verdict |\n"
        "|---|---|---|---|\n";
  for (const Fig4Point& a : r.fig4) {
    if (a.decoupler != 0) continue;
    for (const Fig4Point& b : r.fig4) {
      if (b.decoupler != 1 || b.rho != a.rho) continue;
      const double ea = Planar(a.run.final_error), eb = Planar(b.run.final_error);
      const bool ok_runs = a.run.status == RunStatus::kOk && b.run.status == RunStatus::kOk;
      const bool ok = ok_runs && (a.rho == 0.0 ? (ea < kZeroError && eb < kZeroError) : eb < ea);
      c.holds = c.holds && ok;
      ev << "| " << Num(a.rho) << " | " << StatusOr(a.run, ea) << " | " << StatusOr(b.run, eb)
         << " | " << (ok ? "holds" : "does not hold") << " |\n";
    }
  }
  c.evidence = ev.str();
  return c;
}

// Claim 2: the dynamic error, fixed gait and both cat trots at T = 2 s (Figs. 5-7, 10-12).
Claim DynamicErrorClaim(const Reproduction& r) {
  Claim c =
      NewClaim(2,
               "The modified decoupler reduces the dynamic error for the fixed gait and for both "
               "cat-trot gaits with T = 2 s, on the line and on the circle (Figs. 5-7, 10-12).",
               "sup error after settling, modified < conventional, for each gait and reference");
  c.holds = !r.series.empty();
  std::ostringstream ev;
  ev << "| reference | gait | conventional [m] | modified [m] | verdict |\n"
        "|---|---|---|---|---|\n";
  for (const ErrorSeries& s : r.series) {
    const bool ok = s.run[0].status == RunStatus::kOk && s.run[1].status == RunStatus::kOk &&
                    s.run[1].sup_error < s.run[0].sup_error;
    c.holds = c.holds && ok;
    ev << "| " << s.reference << " | " << s.gait << " | " << StatusOr(s.run[0], s.run[0].sup_error)
       << " | " << StatusOr(s.run[1], s.run[1].sup_error) << " | "
       << (ok ? "holds" : "does not hold") << " |\n";
  }
  c.evidence = ev.str();
  return c;
}

// Claim 3: a longer period gives a larger sup error (Figs. 8-9, 13-14).
Claim PeriodClaim(const Reproduction& r) {
  Claim c = NewClaim(
      3, "A longer gait period gives a larger sup error after settling (Figs. 8-9, 13-14).",
      "sup error strictly increasing from each swept period to the next, on every curve "
      "(reference x gait x decoupler)");
  c.holds = !r.sweeps.empty();
  std::ostringstream ev;
  ev << "| reference | gait | decoupler | increasing steps | sup error at shortest / longest "
        "period [m] | decreases at |\n|---|---|---|---|---|---|\n";
  for (const PeriodSweep& w : r.sweeps) {
    for (int d = 0; d < kPaperDecouplers; ++d) {
      const std::vector<RunSummary>& runs = w.run[d];
      int increasing = 0;
      std::string decreases;
      for (size_t k = 1; k < runs.size(); ++k) {
        if (runs[k].sup_error > runs[k - 1].sup_error) {
          ++increasing;
        } else {
          decreases += (decreases.empty() ? "" : ", ") + Num(w.periods[k - 1]) + " -> " +
                       Num(w.periods[k]) + " s";
        }
      }
      const bool ok = AllOk(runs) && increasing == static_cast<int>(runs.size()) - 1;
      c.holds = c.holds && ok;
      ev << "| " << w.reference << " | " << w.gait << " | " << kDecouplers[d] << " | " << increasing
         << " of " << (runs.empty() ? 0 : runs.size() - 1) << " | "
         << (runs.empty() ? "-" : Num(runs.front().sup_error) + " / " + Num(runs.back().sup_error))
         << " | " << (decreases.empty() ? "-" : decreases) << " |\n";
    }
  }
  c.evidence = ev.str();
  return c;
}

// Claim 4: the modified decoupler helps most at long periods, little at short ones.
Claim LongPeriodClaim(const Reproduction& r) {
  Claim c = NewClaim(
      4,
      "The modified decoupler helps most for long periods, and makes little difference for "
      "short ones (Figs. 8-9, 13-14).",
      "reduction d(T) = sup_conventional - sup_modified larger at the longest period than at "
      "the shortest, and the relative difference d / sup_conventional within " +
          Num(100 * kLittleDifference) + " % at the shortest period");
  c.holds = !r.sweeps.empty();
  std::ostringstream ev;
  ev << "| reference | gait | d at shortest [m] (relative) | d at longest [m] (relative) | "
        "d at shortest / largest sup error of the figure | verdict |\n"
        "|---|---|---|---|---|---|\n";
  for (const PeriodSweep& w : r.sweeps) {
    if (w.periods.empty()) continue;
    const RunSummary &c0 = w.run[0].front(), &m0 = w.run[1].front();
    const RunSummary &c1 = w.run[0].back(), &m1 = w.run[1].back();
    const double d0 = c0.sup_error - m0.sup_error, d1 = c1.sup_error - m1.sup_error;
    const double rel0 = std::abs(d0) / c0.sup_error, rel1 = std::abs(d1) / c1.sup_error;
    const bool ok = AllOk(w.run[0]) && AllOk(w.run[1]) && d1 > d0 && rel0 < kLittleDifference;
    c.holds = c.holds && ok;
    // On the scale of the figure (its largest sup error) a difference can be invisible
    // while large in relative terms; both are reported, the verdict uses the relative one.
    double largest = 0.0;
    for (int d = 0; d < kPaperDecouplers; ++d) {
      for (const RunSummary& s : w.run[d]) largest = std::max(largest, s.sup_error);
    }
    ev << "| " << w.reference << " | " << w.gait << " | " << Num(d0) << " (" << Num(100 * rel0, 3)
       << " %) | " << Num(d1) << " (" << Num(100 * rel1, 3) << " %) | "
       << Num(100 * std::abs(d0) / largest, 2) << " % | " << (ok ? "holds" : "does not hold")
       << " |\n";
  }
  c.evidence = ev.str();
  return c;
}

// Claim 5: the continuous switch beats the instant one.
Claim ContinuousClaim(const Reproduction& r) {
  Claim c =
      NewClaim(5,
               "The continuous switch gives a smaller sup error than the instant switch at equal "
               "period and decoupler (sections 7.2-7.3).",
               "sup error continuous < instant at every swept period, per reference and "
               "decoupler");
  c.holds = false;
  std::ostringstream ev;
  ev << "| reference | decoupler | periods where continuous < instant | exceptions |\n"
        "|---|---|---|---|\n";
  bool any = false, all = true;
  for (const PeriodSweep& inst : r.sweeps) {
    if (inst.gait != "cat_trot_instant") continue;
    for (const PeriodSweep& cont : r.sweeps) {
      if (cont.gait != "cat_trot_continuous" || cont.reference != inst.reference) continue;
      for (int d = 0; d < kPaperDecouplers; ++d) {
        int better = 0;
        std::string exceptions;
        for (size_t k = 0; k < inst.periods.size(); ++k) {
          const RunSummary &a = inst.run[d][k], &b = cont.run[d][k];
          if (a.status == RunStatus::kOk && b.status == RunStatus::kOk &&
              b.sup_error < a.sup_error) {
            ++better;
          } else {
            exceptions += (exceptions.empty() ? "" : ", ") + std::string("T = ") +
                          Num(inst.periods[k]) + " s (" + StatusOr(b, b.sup_error) + " vs " +
                          StatusOr(a, a.sup_error) + ")";
          }
        }
        any = true;
        all = all && better == static_cast<int>(inst.periods.size());
        ev << "| " << inst.reference << " | " << kDecouplers[d] << " | " << better << " of "
           << inst.periods.size() << " | " << (exceptions.empty() ? "-" : exceptions) << " |\n";
      }
    }
  }
  c.holds = any && all;
  c.evidence = ev.str();
  return c;
}

// Claim 6: no run diverges (section 8).
Claim NoDivergenceClaim(const Reproduction& r) {
  Claim c = NewClaim(6, "All references are tracked: no run diverges (section 8).",
                     "every run of the paper's two decouplers ends with status ok");
  std::vector<std::string> failed;
  int runs = 0;
  auto note = [&](const std::string& what, const RunSummary& s) {
    ++runs;
    if (s.status != RunStatus::kOk) {
      failed.push_back(what + ": " + RunStatusName(s.status) + " at t = " + Num(s.t_end) + " s (" +
                       s.cause + ")");
    }
  };
  for (const Fig4Point& p : r.fig4) {
    if (p.decoupler < kPaperDecouplers) note("Fig. 4 " + p.label, p.run);
  }
  for (const ErrorSeries& s : r.series) {
    for (int d = 0; d < kPaperDecouplers; ++d) note(s.config[d], s.run[d]);
  }
  for (const PeriodSweep& w : r.sweeps) {
    for (int d = 0; d < kPaperDecouplers; ++d) {
      for (size_t k = 0; k < w.periods.size(); ++k) {
        note(w.config[d] + " with T = " + Num(w.periods[k]) + " s", w.run[d][k]);
      }
    }
  }
  c.holds = failed.empty() && runs > 0;
  std::ostringstream ev;
  ev << runs - static_cast<int>(failed.size()) << " of " << runs << " runs ok";
  for (const std::string& f : failed) ev << "; " << f;
  ev << "\n";
  c.evidence = ev.str();
  return c;
}

}  // namespace

namespace {

// The Fig. 4 points and their jobs (the first jobs of the list).
bool PlanFig4(const ReproduceOptions& o, Reproduction* r, std::vector<Job>* jobs,
              io::ConfigError* error) {
  r->fig4.resize(std::size(kFig4));
  for (size_t i = 0; i < std::size(kFig4); ++i) {
    const Fig4Spec& f = kFig4[i];
    Fig4Point& p = r->fig4[i];
    p.label = f.label;
    p.decoupler = f.decoupler;
    p.rho = f.rho;
    p.paper = Eigen::Vector2d(f.e_x, f.e_y);
    Job job;
    const std::string file = ConfigFile(std::string("setpoint_rho") + f.rho_text, f.decoupler);
    if (!LoadExperiment(o, file, f.decoupler, {}, &job.config, error)) return false;
    if (i == 0) r->setpoint_config = job.config;
    job.summary = &p.run;  // r->fig4 has its final size
    jobs->push_back(std::move(job));
  }
  return true;
}

// The error series (Figs. 5-7, 10-12) and period sweeps (Figs. 8-9, 13-14) of each
// reference, without their runs.
bool PlanFigures(const ReproduceOptions& o, Reproduction* r, io::ConfigError* error) {
  for (const std::string& ref : o.references) {
    if (ref != "line" && ref != "circle") {
      *error =
          io::ConfigError{"reproduce", 0, "", "unknown reference '" + ref + "' (line, circle)"};
      return false;
    }
    int figure = ref == "line" ? 5 : 10;
    for (const GaitSpec& g : kGaits) {
      ErrorSeries s;
      s.figure = "fig" + std::to_string(figure++);
      s.reference = ref;
      s.gait = g.gait;
      for (int d = 0; d < kNumDecouplers; ++d) s.config[d] = ConfigFile(ref + "_" + g.file_part, d);
      r->series.push_back(s);
    }
    for (const GaitSpec& g : kGaits) {
      if (std::string(g.gait) == "fixed") continue;
      PeriodSweep w;
      w.figure = "fig" + std::to_string(figure++);
      w.reference = ref;
      w.gait = g.gait;
      w.periods = o.periods;
      for (int d = 0; d < kNumDecouplers; ++d) {
        w.config[d] = ConfigFile(ref + "_" + g.file_part, d);
        w.run[d].resize(o.periods.size());
      }
      r->sweeps.push_back(w);
    }
  }
  return true;
}

// The jobs of the series and sweeps. Jobs point into r's vectors, so they are made only once
// those vectors are final.
bool PlanFigureJobs(const ReproduceOptions& o, Reproduction* r, std::vector<Job>* jobs,
                    io::ConfigError* error) {
  const std::string series_interval = "output.interval=" + Full(o.series_interval);
  for (ErrorSeries& s : r->series) {
    for (int d = 0; d < kNumDecouplers; ++d) {
      Job job;
      if (!LoadExperiment(o, s.config[d], d, {series_interval}, &job.config, error)) return false;
      if (s.reference == "line" && s.gait == "fixed" && d == 1) r->line_config = job.config;
      if (s.reference == "circle" && s.gait == "fixed" && d == 1) r->circle_config = job.config;
      job.summary = &s.run[d];
      job.t = &s.t[d];
      job.error = &s.error[d];
      jobs->push_back(std::move(job));
    }
  }
  for (PeriodSweep& w : r->sweeps) {
    for (int d = 0; d < kNumDecouplers; ++d) {
      for (size_t k = 0; k < w.periods.size(); ++k) {
        Job job;
        if (!LoadExperiment(o, w.config[d], d, {"gait.period=" + Full(w.periods[k])}, &job.config,
                            error)) {
          return false;
        }
        job.summary = &w.run[d][k];
        jobs->push_back(std::move(job));
      }
    }
  }
  return true;
}

// Runs every job on the engine and stores each result where its job points.
void RunJobs(const std::vector<Job>& jobs, int threads,
             const std::function<void(int, int)>& on_done) {
  const int total = static_cast<int>(jobs.size());
  std::function<void(int, const JobResult&)> report;
  if (on_done) report = [&](int done, const JobResult&) { on_done(done, total); };
  std::vector<JobResult> results = RunBatch<JobResult>(
      total, threads,
      [&jobs](int i) {
        const Job& job = jobs[i];
        JobResult result;
        TrajectorySink sink;
        if (job.t != nullptr) {
          sink = [&result](const TrajectorySample& s) {
            result.t.push_back(s.t);
            result.error.push_back(s.error.head<2>());
          };
        }
        result.summary = Simulate(job.config, sink);
        return result;
      },
      report);
  for (int i = 0; i < total; ++i) {
    *jobs[i].summary = results[i].summary;
    if (jobs[i].t != nullptr) {
      *jobs[i].t = std::move(results[i].t);
      *jobs[i].error = std::move(results[i].error);
    }
  }
}

}  // namespace

bool Reproduce(const ReproduceOptions& o, Reproduction* out, io::ConfigError* error,
               const std::function<void(int, int)>& on_done) {
  Reproduction r;
  r.options = o;
  std::vector<Job> jobs;
  // Everything is loaded before anything runs, so a bad config stops the whole command.
  if (!PlanFig4(o, &r, &jobs, error) || !PlanFigures(o, &r, error) ||
      !PlanFigureJobs(o, &r, &jobs, error)) {
    return false;
  }

  const auto start = std::chrono::steady_clock::now();
  RunJobs(jobs, o.jobs, on_done);
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.runs = static_cast<int>(jobs.size());
  r.claims = EvaluateClaims(r);
  *out = std::move(r);
  return true;
}

std::vector<Claim> EvaluateClaims(const Reproduction& r) {
  return {SetpointClaim(r),   DynamicErrorClaim(r), PeriodClaim(r),        LongPeriodClaim(r),
          ContinuousClaim(r), NoDivergenceClaim(r), ExactDecouplerClaim(r)};
}

namespace {

// The settings table of REPORT.md: what made the figures.
std::string SettingsTable(const Reproduction& r) {
  std::ostringstream s;
  const Config& c = r.line_config.sim.duration > 0 ? r.line_config : r.setpoint_config;
  const auto vec = [](const auto& v) {
    std::string out = "(";
    for (int i = 0; i < v.size(); ++i) out += (i ? ", " : "") + Num(v[i]);
    return out + ")";
  };
  const ControllerConfig& k = c.controller;
  s << "| setting | value |\n|---|---|\n"
    << "| attitude gains k1, k2, k3 (K_P1, K_P2, K_P3 diagonals, roll/pitch/yaw) | "
    << vec(k.attitude.k1) << ", " << vec(k.attitude.k2) << ", " << vec(k.attitude.k3) << " |\n"
    << "| altitude gains (K_PZ1, K_PZ2, K_PZ3) | (" << Num(k.altitude.k1) << ", "
    << Num(k.altitude.k2) << ", " << Num(k.altitude.k3) << ") |\n"
    << "| position gains (K_X1, K_Y1), (K_X2, K_Y2) | " << vec(k.position.k1) << ", "
    << vec(k.position.k2) << " |\n"
    << "| duration: setpoint, line, circle | " << Num(r.setpoint_config.sim.duration) << " s, "
    << Num(r.line_config.sim.duration) << " s, " << Num(r.circle_config.sim.duration) << " s |\n"
    << "| settle window (sup error, ise, iae) | t >= " << Num(c.sim.settle_time) << " s |\n"
    << "| initial position: setpoint and line, circle | " << vec(r.line_config.initial.position)
    << ", " << vec(r.circle_config.initial.position)
    << " m (at rest, level, |varpi| = " << Num(std::abs(c.initial.rotor_speed[0])) << " rad/s) |\n"
    << "| integrator | " << c.sim.integrator << ", step " << Num(c.sim.step)
    << " s, steps end at every gait switch |\n"
    << "| cat-trot amplitude | " << Num(c.gait.amplitude) << " rad |\n"
    << "| periods of Figs. 8-9, 13-14 | ";
  for (size_t i = 0; i < r.options.periods.size(); ++i) {
    s << (i ? ", " : "") << Num(r.options.periods[i]);
  }
  s << " s |\n| circle acceleration feed-forward | "
    << (r.circle_config.reference.acceleration_feedforward ? "on" : "off (section 6.3)") << " |\n";
  if (!r.options.overrides.empty()) {
    s << "| overrides applied to every experiment | ";
    for (size_t i = 0; i < r.options.overrides.size(); ++i) {
      s << (i ? ", " : "") << "`" << r.options.overrides[i] << "`";
    }
    s << " |\n";
  }
  return s.str();
}

std::string Fig4Csv(const Reproduction& r) {
  std::ostringstream s;
  s << "label,decoupler,rho[rad],paper_e_X[m],paper_e_Y[m],e_X[m],e_Y[m],diff_X[m],diff_Y[m],"
       "status\n";
  for (const Fig4Point& p : r.fig4) {
    const Eigen::Vector3d& e = p.run.final_error;
    // The exact decoupler's points have no printed value: empty fields.
    const auto cell = [](double v) { return std::isnan(v) ? std::string() : Full(v); };
    s << p.label << "," << kDecouplers[p.decoupler] << "," << Full(p.rho) << "," << cell(p.paper[0])
      << "," << cell(p.paper[1]) << "," << Full(e[0]) << "," << Full(e[1]) << ","
      << cell(e[0] - p.paper[0]) << "," << cell(e[1] - p.paper[1]) << ","
      << RunStatusName(p.run.status) << "\n";
  }
  return s.str();
}

std::string SeriesCsv(const ErrorSeries& s) {
  std::ostringstream out;
  out << "t[s]";
  for (const char* d : kDecouplers) out << ",e_X_" << d << "[m],e_Y_" << d << "[m]";
  out << "\n";
  size_t n = 0;
  for (int d = 0; d < kNumDecouplers; ++d) n = std::max(n, s.t[d].size());
  for (size_t i = 0; i < n; ++i) {
    int longest = 0;  // a run that reached this row
    while (s.t[longest].size() <= i) ++longest;
    out << Full(s.t[longest][i]);
    for (int d = 0; d < kNumDecouplers; ++d) {
      if (i < s.error[d].size()) {
        out << "," << Full(s.error[d][i][0]) << "," << Full(s.error[d][i][1]);
      } else {
        out << ",,";  // that run stopped earlier
      }
    }
    out << "\n";
  }
  return out.str();
}

std::string SweepCsvText(const PeriodSweep& w) {
  std::ostringstream out;
  out << "period[s]";
  for (const char* d : kDecouplers) out << ",sup_error_" << d << "[m],status_" << d;
  out << "\n";
  for (size_t k = 0; k < w.periods.size(); ++k) {
    out << Full(w.periods[k]);
    for (int d = 0; d < kNumDecouplers; ++d) {
      out << "," << Full(w.run[d][k].sup_error) << "," << RunStatusName(w.run[d][k].status);
    }
    out << "\n";
  }
  return out.str();
}

std::string GaitTitle(const std::string& gait) {
  if (gait == "fixed") return "fixed gait rho = 0.65";
  if (gait == "cat_trot_instant") return "cat trot, instant switch";
  return "cat trot, continuous switch";
}

// The gnuplot commands of each figure; data from the figure's CSV.
std::string Fig4Plot(const std::string& csv) {
  const std::string d = io::GnuplotQuote(csv);
  return "set datafile separator ','\nset grid\nset key outside right\n"
         "set title 'Fig. 4: steady-state errors at the setpoint (A conventional, B modified, C "
         "exact)'\n"
         "set xlabel 'e_X [m]'\nset ylabel 'e_Y [m]'\n"
         "plot " +
         d +
         " skip 1 using (strcol(2) eq 'conventional' ? $4 : 1/0):5 with points pt 6 ps 2 "
         "lc 1 title 'paper, conventional (A)', \\\n"
         "     " +
         d +
         " skip 1 using (strcol(2) eq 'modified' ? $4 : 1/0):5 with points pt 6 ps 2 lc 2 "
         "title 'paper, modified (B)', \\\n"
         "     " +
         d +
         " skip 1 using (strcol(2) eq 'conventional' ? $6 : 1/0):7 with points pt 7 lc 1 "
         "title 'tiltopt, conventional', \\\n"
         "     " +
         d +
         " skip 1 using (strcol(2) eq 'modified' ? $6 : 1/0):7 with points pt 7 lc 2 "
         "title 'tiltopt, modified', \\\n"
         "     " +
         d +
         " skip 1 using (strcol(2) eq 'exact' ? $6 : 1/0):7 with points pt 5 lc 3 "
         "title 'tiltopt, exact (C)', \\\n"
         "     " +
         d + " skip 1 using 6:7:1 with labels offset 1.5,0.8 notitle\n";
}

std::string SeriesPlot(const ErrorSeries& s, const std::string& csv) {
  const std::string d = io::GnuplotQuote(csv);
  const std::string title = s.figure.substr(3) + ": errors over time, " + s.reference + ", " +
                            GaitTitle(s.gait) + (s.gait == "fixed" ? "" : ", T = 2 s");
  return "set datafile separator ','\nset grid\nset key outside right\n"
         "set title " +
         io::GnuplotQuote("Fig. " + title) +
         "\n"
         "set xlabel 't [s]'\nset ylabel 'error [m]'\n"
         "plot " +
         d +
         " skip 1 using 1:2 with lines lc rgb '#d4a017' title 'e_X conventional', \\\n"
         "     " +
         d +
         " skip 1 using 1:3 with lines lc rgb '#7b2d8e' title 'e_Y conventional', \\\n"
         "     " +
         d +
         " skip 1 using 1:4 with lines lc rgb '#1f5fbf' title 'e_X modified', \\\n"
         "     " +
         d +
         " skip 1 using 1:5 with lines lc rgb '#c0392b' title 'e_Y modified', \\\n"
         "     " +
         d +
         " skip 1 using 1:6 with lines lc rgb '#2e8b57' title 'e_X exact', \\\n"
         "     " +
         d + " skip 1 using 1:7 with lines lc rgb '#ff8c00' title 'e_Y exact'\n";
}

std::string SweepPlot(const PeriodSweep& w, const std::string& csv) {
  const std::string d = io::GnuplotQuote(csv);
  const std::string title = "Fig. " + w.figure.substr(3) + ": sup error after settling, " +
                            w.reference + ", " + GaitTitle(w.gait);
  return "set datafile separator ','\nset grid\nset key top left\n"
         "set title " +
         io::GnuplotQuote(title) +
         "\n"
         "set xlabel 'gait period T [s]'\nset ylabel 'sup error [m]'\n"
         "plot " +
         d +
         " skip 1 using 1:(strcol(3) eq 'ok' ? $2 : 1/0) with linespoints lc rgb "
         "'#c0392b' pt 7 title 'conventional', \\\n"
         "     " +
         d +
         " skip 1 using 1:(strcol(5) eq 'ok' ? $4 : 1/0) with linespoints lc rgb "
         "'#1f5fbf' pt 7 title 'modified', \\\n"
         "     " +
         d +
         " skip 1 using 1:(strcol(7) eq 'ok' ? $6 : 1/0) with linespoints lc rgb "
         "'#2e8b57' pt 5 title 'exact'\n";
}

// REPORT.md in sections; `pngs` names the images that were drawn (none without gnuplot,
// not one whose plot failed).
bool Drawn(const std::vector<std::string>& pngs, const std::string& name) {
  return std::find(pngs.begin(), pngs.end(), name) != pngs.end();
}

void ClaimsSection(const Reproduction& r, std::ostringstream& s) {
  s << "## Claims\n\n| # | claim | tested | verdict |\n|---|---|---|---|\n";
  for (const Claim& c : r.claims) {
    s << "| " << c.number << " | " << c.text << " | " << c.criterion << " | **"
      << (c.holds ? "holds" : "does not hold") << "** |\n";
  }
  s << "\nA claim that does not hold is reported with its numbers; the settings were not "
       "tuned to make it pass.\n\n";
  for (const Claim& c : r.claims) {
    s << "### Claim " << c.number << ": " << (c.holds ? "holds" : "does not hold") << "\n\n"
      << c.text << "\n\n"
      << c.evidence << "\n";
  }
}

void Fig4Section(const Reproduction& r, const std::vector<std::string>& pngs,
                 std::ostringstream& s) {
  s << "## Fig. 4: setpoint steady-state errors\n\n"
    << "Final (e_X, e_Y) after " << Num(r.setpoint_config.sim.duration)
    << " s against the printed pairs (A = conventional, B = modified; the paper's text swaps "
       "the labels, its numbers settle them; C = the exact decoupler, not in the paper).\n\n"
    << "| point | decoupler | rho | paper [m] | tiltopt [m] | difference [m] |\n"
       "|---|---|---|---|---|---|\n";
  for (const Fig4Point& p : r.fig4) {
    const Eigen::Vector3d& e = p.run.final_error;
    const bool printed = !std::isnan(p.paper[0]);
    s << "| " << p.label << " | " << kDecouplers[p.decoupler] << " | " << Num(p.rho) << " | "
      << (printed ? "(" + Num(p.paper[0], 3) + ", " + Num(p.paper[1], 3) + ")" : "-") << " | ("
      << Num(e[0]) << ", " << Num(e[1]) << ") | "
      << (printed ? "(" + Num(e[0] - p.paper[0], 2) + ", " + Num(e[1] - p.paper[1], 2) + ")" : "-")
      << " |\n";
  }
  if (Drawn(pngs, "fig4.png")) s << "\n![Fig. 4](fig4.png)\n";
  s << "\nData: `fig4.csv`.\n\n";
}

void SeriesSection(const Reproduction& r, const std::vector<std::string>& pngs,
                   std::ostringstream& s) {
  s << "## Errors over time (Figs. 5-7, 10-12)\n\n"
    << "| figure | reference | gait | sup error conventional [m] | sup error modified [m] | "
       "sup error exact [m] |\n"
       "|---|---|---|---|---|---|\n";
  for (const ErrorSeries& e : r.series) {
    s << "| " << e.figure.substr(3) << " | " << e.reference << " | " << GaitTitle(e.gait);
    for (int d = 0; d < kNumDecouplers; ++d) s << " | " << StatusOr(e.run[d], e.run[d].sup_error);
    s << " |\n";
  }
  s << "\n";
  for (const ErrorSeries& e : r.series) {
    if (Drawn(pngs, e.figure + ".png")) {
      s << "![Fig. " << e.figure.substr(3) << "](" << e.figure << ".png)\n";
    }
  }
  s << "\nData: `fig5.csv` ... `fig12.csv` (e_X, e_Y of the three decouplers every "
    << Num(r.options.series_interval) << " s).\n\n";
}

void SweepsSection(const Reproduction& r, const std::vector<std::string>& pngs,
                   std::ostringstream& s) {
  s << "## Sup error against the gait period (Figs. 8-9, 13-14)\n\n";
  for (const PeriodSweep& w : r.sweeps) {
    s << "### Fig. " << w.figure.substr(3) << ": " << w.reference << ", " << GaitTitle(w.gait)
      << "\n\n| T [s] | conventional [m] | modified [m] | exact [m] |\n|---|---|---|---|\n";
    for (size_t k = 0; k < w.periods.size(); ++k) {
      s << "| " << Num(w.periods[k]);
      for (int d = 0; d < kNumDecouplers; ++d) {
        s << " | " << StatusOr(w.run[d][k], w.run[d][k].sup_error);
      }
      s << " |\n";
    }
    if (Drawn(pngs, w.figure + ".png")) {
      s << "\n![Fig. " << w.figure.substr(3) << "](" << w.figure << ".png)\n";
    }
    s << "\n";
  }
}

std::string Report(const Reproduction& r, const std::vector<std::string>& pngs) {
  std::ostringstream s;
  s << "# Reproduction of the paper's experiments\n\n"
    << "Shen, Ma, Tsuchiya, \"Feedback Linearization Based Tracking Control of A Tilt-rotor "
       "with Cat-trot Gait Plan\", sections 6-7, regenerated by `tiltopt reproduce` (tiltopt "
    << io::TiltoptVersion() << ") from `" << r.options.configs_dir << "/`: " << r.runs
    << " simulations in " << Num(r.wall_time_s, 3) << " s.\n\n"
    << "## Settings\n\nThe paper does not print its durations, settle window, swept periods, "
       "initial position or integrator, and its printed attitude gains are unstable "
       "(see README); these are the settings that made every figure below.\n\n"
    << SettingsTable(r) << "\n";
  ClaimsSection(r, s);
  Fig4Section(r, pngs, s);
  SeriesSection(r, pngs, s);
  SweepsSection(r, pngs, s);
  return s.str();
}

}  // namespace

bool WriteReproduction(const Reproduction& r, const std::string& dir, std::string* error,
                       std::vector<std::string>* warnings) {
  std::vector<std::string> pngs;
  auto write = [&](const std::string& name, const std::string& text) {
    return io::WriteFileAtomic((fs::path(dir) / name).string(), text, error);
  };
  auto plot = [&](const std::string& name, const std::string& body) {
    std::string note;
    switch (io::RenderGnuplot((fs::path(dir) / name).string(), body, 900, 600, &note)) {
      case io::PlotStatus::kWritten:
        pngs.push_back(name);
        break;
      case io::PlotStatus::kSkipped:
        break;
      case io::PlotStatus::kFailed:
        warnings->push_back(note);
        break;
    }
  };
  const auto csv_path = [&](const std::string& name) { return (fs::path(dir) / name).string(); };

  if (!r.fig4.empty()) {
    if (!write("fig4.csv", Fig4Csv(r))) return false;
    plot("fig4.png", Fig4Plot(csv_path("fig4.csv")));
  }
  for (const ErrorSeries& s : r.series) {
    for (int d = 0; d < kNumDecouplers; ++d) {
      if (!s.run[d].trajectory_truncated) continue;
      warnings->push_back(s.figure + ": the " + kDecouplers[d] +
                          " decoupler's curve stops at output.max_rows rows, then jumps to "
                          "its end; raise output.max_rows");
    }
    if (!write(s.figure + ".csv", SeriesCsv(s))) return false;
    plot(s.figure + ".png", SeriesPlot(s, csv_path(s.figure + ".csv")));
  }
  for (const PeriodSweep& w : r.sweeps) {
    if (!write(w.figure + ".csv", SweepCsvText(w))) return false;
    plot(w.figure + ".png", SweepPlot(w, csv_path(w.figure + ".csv")));
  }
  return write("REPORT.md", Report(r, pngs));
}

}  // namespace tiltopt::study
