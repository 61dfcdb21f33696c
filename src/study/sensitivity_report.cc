// The files of `tiltopt sensitivity` (see WriteSensitivityReport in sensitivity.h): CSVs
// with every number (17 significant digits), gnuplot PNGs and REPORT.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "tiltopt/io/gnuplot.h"
#include "tiltopt/io/results.h"
#include "tiltopt/study/sensitivity.h"

namespace tiltopt::study {
namespace {

namespace fs = std::filesystem;

constexpr char kGradientsCsv[] = "gradients.csv";
constexpr char kHessianCsv[] = "hessian.csv";
constexpr char kEigenCsv[] = "eigen.csv";
constexpr char kMarginsCsv[] = "margins.csv";
constexpr char kMonteCarloCsv[] = "montecarlo.csv";
constexpr char kMonteCarloSummaryCsv[] = "montecarlo_summary.csv";
constexpr char kTornadoPng[] = "tornado.png";

// CSV number: exact round trip; nan/inf spelled out.
std::string Num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// Report number: 4 significant digits, "-" for NaN.
std::string Short(double v, int digits = 4) {
  if (std::isnan(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string Percent(double fraction) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%+.2f %%", 100.0 * fraction);
  return buf;
}

// Markdown table cell: a '|' would split the cell.
std::string Cell(std::string s) {
  for (size_t p = 0; (p = s.find('|', p)) != std::string::npos; p += 2) s.replace(p, 1, "\\|");
  return s;
}

std::string Join(const std::vector<std::string>& v, const std::string& sep = ", ") {
  std::string out;
  for (const std::string& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

std::string DistributionText(const Distribution& d) { return d.key + "=" + d.spec; }

// ---- CSVs -------------------------------------------------------------------------------

std::string GradientsCsv(const LocalSensitivity& l) {
  std::ostringstream o;
  o << "param,value,metric,metric_value,d_metric_d_param_ad,d_metric_d_param_fd,fd_step,"
       "fd_resolution,rel_error,elasticity,method\n";
  for (size_t j = 0; j < l.params.size(); ++j) {
    for (size_t k = 0; k < l.metrics.size(); ++k) {
      o << l.params[j] << "," << Num(l.values[j]) << "," << l.metrics[k] << ","
        << Num(l.metric_values[k]) << "," << Num(l.gradient_ad(k, j)) << ","
        << Num(l.gradient_fd(k, j)) << "," << Num(l.fd_steps(0, j)) << ","
        << Num(l.fd_resolution(k, j)) << "," << Num(l.relative_error(k, j)) << ","
        << Num(l.elasticity(k, j)) << "," << (l.by_differences[j] ? "differences" : "ad") << "\n";
    }
  }
  return o.str();
}

std::string MatrixCsv(const std::vector<std::string>& names, const Eigen::MatrixXd& m) {
  std::ostringstream o;
  o << "param";
  for (const std::string& n : names) o << "," << n;
  o << "\n";
  for (size_t i = 0; i < names.size(); ++i) {
    o << names[i];
    for (size_t j = 0; j < names.size(); ++j) o << "," << Num(m(i, j));
    o << "\n";
  }
  return o.str();
}

std::string EigenCsv(const LocalSensitivity& l) {
  std::ostringstream o;
  o << "index,eigenvalue,poorly_determined,combination";
  for (const std::string& p : l.params) o << "," << p;
  o << "\n";
  for (int i = 0; i < l.eigenvalues.size(); ++i) {
    o << i << "," << Num(l.eigenvalues[i]) << "," << (l.poorly_determined[i] ? 1 : 0) << ","
      << io::CsvField(l.combinations[i]);
    for (int j = 0; j < l.eigenvectors.rows(); ++j) o << "," << Num(l.eigenvectors(j, i));
    o << "\n";
  }
  return o.str();
}

std::string SweepCsv(const ParameterSweep& s, const std::vector<std::string>& metrics) {
  std::ostringstream o;
  o << "value,relative_change,status,invertibility,routh,good";
  for (const std::string& m : metrics) o << "," << m;
  o << ",cause\n";
  const double scale = s.nominal == 0 ? 1.0 : std::abs(s.nominal);
  for (const SweepSample& p : s.samples) {
    o << Num(p.value) << "," << Num((p.value - s.nominal) / scale) << "," << p.status << ","
      << (p.invertibility ? 1 : 0) << "," << (p.routh ? 1 : 0) << "," << (p.good() ? 1 : 0);
    for (double v : p.metrics) o << "," << Num(v);
    o << "," << io::CsvField(p.cause) << "\n";
  }
  return o.str();
}

std::string MarginsCsv(const std::vector<ParameterSweep>& sweeps) {
  std::ostringstream o;
  o << "param,nominal,direction,criterion,found,boundary,margin,cause\n";
  for (const ParameterSweep& s : sweeps) {
    for (int dir = 0; dir < 2; ++dir) {
      const std::pair<const char*, const Boundary*> rows[3] = {
          {"any", &s.any[dir]}, {"run", &s.run[dir]}, {"conditions", &s.conditions[dir]}};
      for (const auto& [name, b] : rows) {
        o << s.param << "," << Num(s.nominal) << "," << (dir == 0 ? "down" : "up") << "," << name
          << "," << (b->found ? 1 : 0) << "," << (b->found ? Num(b->value) : "") << ","
          << (b->found ? Num(b->margin) : "") << "," << io::CsvField(b->cause) << "\n";
      }
    }
  }
  return o.str();
}

std::string MonteCarloCsv(const MonteCarloResult& r) {
  std::ostringstream o;
  o << "sample";
  for (const std::string& k : r.keys) o << "," << k;
  o << ",status,cause";
  for (const std::string& m : r.metrics) o << "," << m;
  o << "\n";
  for (size_t i = 0; i < r.samples.size(); ++i) {
    const MonteCarloSample& s = r.samples[i];
    o << i;
    for (double v : s.values) o << "," << Num(v);
    o << "," << s.status << "," << s.cause;
    for (double v : s.metrics) o << "," << Num(v);
    o << "\n";
  }
  return o.str();
}

std::string MonteCarloSummaryCsv(const MonteCarloResult& r) {
  std::ostringstream o;
  const double n = static_cast<double>(r.samples.size());
  o << "metric,count,mean,std,min,p5,p50,p95,max,samples,ok,diverged,singular,invalid,"
       "fraction_diverged,fraction_singular\n";
  for (size_t k = 0; k < r.metrics.size(); ++k) {
    const MetricStats& s = r.stats[k];
    o << r.metrics[k] << "," << s.count << "," << Num(s.mean) << "," << Num(s.std) << ","
      << Num(s.min) << "," << Num(s.p5) << "," << Num(s.p50) << "," << Num(s.p95) << ","
      << Num(s.max) << "," << r.samples.size() << "," << r.ok << "," << r.diverged << ","
      << r.singular << "," << r.invalid << "," << Num(r.diverged / n) << "," << Num(r.singular / n)
      << "\n";
  }
  return o.str();
}

// ---- Plots ------------------------------------------------------------------------------

// Inline gnuplot data block (gnuplot >= 5): no temporary data files to clean up.
std::string DataBlock(const std::string& name, const std::string& rows) {
  return "$" + name + " << EOD\n" + rows + "EOD\n";
}

io::PlotStatus TornadoPlot(const std::string& png, const LocalSensitivity& l, std::string* note) {
  const auto it = std::find(l.metrics.begin(), l.metrics.end(), l.objective);
  const int k = static_cast<int>(it - l.metrics.begin());
  std::vector<int> order;
  for (size_t j = 0; j < l.params.size(); ++j) {
    if (std::isfinite(l.elasticity(k, j))) order.push_back(static_cast<int>(j));
  }
  if (order.empty()) {
    *note = "no finite elasticity; " + png + " not written";
    return io::PlotStatus::kFailed;
  }
  // Smallest first: gnuplot draws row 0 at the bottom, so the largest bar ends on top.
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return std::abs(l.elasticity(k, a)) < std::abs(l.elasticity(k, b));
  });
  std::ostringstream rows;
  for (size_t r = 0; r < order.size(); ++r) {
    const double e = l.elasticity(k, order[r]);
    // Double quotes: gnuplot's data files quote with them (single quotes would be shown).
    rows << r << " " << Num(e) << " \"" << l.params[order[r]] << "\"\n";
  }
  std::ostringstream gp;
  gp << DataBlock("bars", rows.str()) << "set title "
     << io::GnuplotQuote("elasticity d ln " + l.objective + " / d ln p at the nominal config")
     << "\n"
     << "set grid x\nset yzeroaxis lt -1\nunset key\n"
     << "set yrange [-0.7:" << order.size() - 0.3 << "]\n"
     << "set xlabel 'elasticity'\n"
     << "set style fill solid 0.6\n"
     << "plot $bars using ($2/2):1:(abs($2)/2):(0.35):ytic(3) with boxxyerror lc rgb "
        "'#3060a0'\n";
  return io::RenderGnuplot(png, gp.str(), 900,
                           std::max(300, 80 + 40 * static_cast<int>(order.size())), note);
}

io::PlotStatus SweepPlot(const std::string& png, const ParameterSweep& s,
                         const std::vector<std::string>& metrics, std::string* note) {
  // Each metric relative to its value nearest the nominal, so curves of different units
  // share one axis.
  std::ostringstream gp;
  std::vector<std::string> plots;
  size_t nearest = 0;
  for (size_t i = 0; i < s.samples.size(); ++i) {
    if (std::abs(s.samples[i].value - s.nominal) < std::abs(s.samples[nearest].value - s.nominal)) {
      nearest = i;
    }
  }
  for (size_t k = 0; k < metrics.size(); ++k) {
    const double ref = s.samples.empty() ? 1.0 : s.samples[nearest].metrics[k];
    std::ostringstream rows;
    int drawn = 0;
    for (const SweepSample& p : s.samples) {
      if (p.status != "ok" || !std::isfinite(p.metrics[k]) || !std::isfinite(ref) || ref == 0) {
        continue;
      }
      rows << Num(p.value) << " " << Num(p.metrics[k] / ref) << "\n";
      ++drawn;
    }
    if (drawn == 0) continue;
    const std::string name = "m" + std::to_string(k);
    gp << DataBlock(name, rows.str());
    plots.push_back("$" + name + " using 1:2 with linespoints lw 1.5 pt 7 ps 0.6 title " +
                    io::GnuplotQuote(metrics[k]));
  }
  // Failed points are marked along the lowest curve value, so the curves keep the scale.
  double floor = 1.0;
  for (const SweepSample& p : s.samples) {
    for (size_t k = 0; k < metrics.size(); ++k) {
      const double ref = s.samples[nearest].metrics[k];
      if (p.status == "ok" && std::isfinite(p.metrics[k] / ref)) {
        floor = std::min(floor, p.metrics[k] / ref);
      }
    }
  }
  std::ostringstream bad;
  int nbad = 0;
  for (const SweepSample& p : s.samples) {
    if (!p.good()) {
      bad << Num(p.value) << " " << Num(floor) << "\n";
      ++nbad;
    }
  }
  if (nbad > 0) {
    gp << DataBlock("bad", bad.str());
    plots.push_back(
        "$bad using 1:2 with points pt 2 ps 1.5 lc rgb 'red' title 'not ok or a condition "
        "fails'");
  }
  if (plots.empty()) {
    *note = "no point to draw; " + png + " not written";
    return io::PlotStatus::kFailed;
  }
  gp << "set title " << io::GnuplotQuote("one-at-a-time sweep of " + s.param) << "\n"
     << "set grid\nset key below\n"
     << "set xlabel " << io::GnuplotQuote(s.param) << "\n"
     << "set ylabel 'metric / metric at the nominal value'\n"
     << "set arrow from " << Num(s.nominal) << ", graph 0 to " << Num(s.nominal)
     << ", graph 1 nohead dt 3 lc rgb 'gray'\n";
  for (int dir = 0; dir < 2; ++dir) {
    if (s.any[dir].found) {
      gp << "set arrow from " << Num(s.any[dir].value) << ", graph 0 to " << Num(s.any[dir].value)
         << ", graph 1 nohead dt 2 lc rgb 'red'\n";
    }
  }
  gp << "plot " << Join(plots, ", \\\n     ") << "\n";
  return io::RenderGnuplot(png, gp.str(), 1000, 650, note);
}

io::PlotStatus HistogramPlot(const std::string& png, const MonteCarloResult& r, size_t k,
                             std::string* note) {
  std::vector<double> v;
  for (const MonteCarloSample& s : r.samples) {
    if (s.status == "ok" && std::isfinite(s.metrics[k])) v.push_back(s.metrics[k]);
  }
  if (v.empty()) {
    *note = "no ok sample; " + png + " not written";
    return io::PlotStatus::kFailed;
  }
  const double lo = *std::min_element(v.begin(), v.end());
  const double hi = *std::max_element(v.begin(), v.end());
  const int bins = std::clamp(static_cast<int>(std::sqrt(static_cast<double>(v.size()))), 5, 40);
  const double width = hi > lo ? (hi - lo) / bins : std::max(std::abs(lo) * 1e-3, 1e-12);
  std::vector<int> count(bins, 0);
  for (double x : v) {
    ++count[std::clamp(static_cast<int>((x - lo) / width), 0, bins - 1)];
  }
  std::ostringstream rows;
  for (int b = 0; b < bins; ++b) rows << Num(lo + (b + 0.5) * width) << " " << count[b] << "\n";
  const std::string unit = io::MetricUnit(r.metrics[k]);
  std::ostringstream gp;
  gp << DataBlock("hist", rows.str()) << "set title "
     << io::GnuplotQuote("Monte Carlo: " + r.metrics[k] + " over " + std::to_string(v.size()) +
                         " of " + std::to_string(r.samples.size()) + " samples (ok runs)")
     << "\n"
     << "set grid y\nunset key\nset style fill solid 0.6 border -1\n"
     << "set boxwidth " << Num(width * 0.95) << " absolute\n"
     << "set xlabel "
     << io::GnuplotQuote(unit.empty() ? r.metrics[k] : r.metrics[k] + " [" + unit + "]")
     << "\nset ylabel 'samples'\nset yrange [0:*]\n"
     << "plot $hist using 1:2 with boxes lc rgb '#3060a0'\n";
  return io::RenderGnuplot(png, gp.str(), 900, 550, note);
}

// ---- REPORT.md --------------------------------------------------------------------------

// What the Monte Carlo drew (DrawnModel), in words.
std::string DrawnText(const std::string& drawn) {
  if (drawn == "plant") {
    return "Drawn: the plant (plant.*, the simulated vehicle); the controller keeps the "
           "nominal vehicle.* of config.yaml and does not know the sample.";
  }
  if (drawn == "vehicle") {
    return "Drawn: vehicle.*, which is both the controller's model and the plant (unless "
           "config.yaml sets the plant key): each sample gets a perfectly matched controller.";
  }
  return "Drawn: plant.* keys perturb the simulated vehicle only, the others the controller "
         "(and the plant where its key is unset) as well.";
}

// A FailureCause() word, readable.
std::string CauseText(const std::string& cause) {
  if (cause == "rotor_speed") return "rotor speed through zero (or plant.rotor.min_speed)";
  if (cause == "attitude") return "attitude beyond sim.max_attitude";
  if (cause == "position") return "position error beyond sim.max_position_error";
  if (cause == "non_finite") return "non-finite state";
  if (cause == "step_underflow") return "adaptive step size underflow";
  if (cause == "singular") return "decoupling matrix singular (sim.min_decoupling_margin)";
  if (cause == "invalid") return "invalid sample (rejected by the config rules)";
  return cause;
}

std::string MarginText(const Boundary& b) {
  if (!b.found) return "> span";
  return Percent(b.margin) + " (" + Short(b.value, 6) + ")";
}

bool HasPng(const std::vector<std::string>& pngs, const std::string& name) {
  return std::find(pngs.begin(), pngs.end(), name) != pngs.end();
}

// The settings table at the top of the report.
void ReportSettings(const Config& config, const SensitivityOptions& o, std::ostringstream& md) {
  md << "# Sensitivity report\n\n"
     << "Written by tiltopt " << io::TiltoptVersion() << " `sensitivity` on the config in "
     << "[config.yaml](config.yaml) (reference " << config.reference.type << ", gait "
     << config.gait.type << ", decoupler " << config.controller.decoupler << ", "
     << Short(config.sim.duration) << " s, metrics over t >= " << Short(config.sim.settle_time)
     << " s).\n\n"
     << "| setting | value |\n|---|---|\n"
     << "| parameters | " << Cell(Join(o.params)) << " |\n"
     << "| metrics | " << Join(o.metrics) << " |\n"
     << "| Hessian objective | " << o.objective << " |\n"
     << "| sweep span, points | +-" << Short(100 * o.span) << " %, " << o.sweep_points << " |\n"
     << "| Monte Carlo samples, seed | " << o.mc_samples << ", " << o.seed << " |\n";
  std::vector<std::string> dists;
  for (const Distribution& d : o.distributions) dists.push_back(DistributionText(d));
  md << "| distributions | " << Cell(Join(dists)) << " |\n\n";
}

// "## Local sensitivity": the AD gradients against differences, the Hessian's eigen-analysis.
void ReportLocal(const LocalSensitivity* l, const std::vector<std::string>& pngs,
                 std::ostringstream& md) {
  md << "## Local sensitivity\n\n";
  if (!l->ok) {
    md << "The nominal run did not end ok (" << l->status << "): no local analysis.\n\n";
  } else {
    md << "Gradients by forward-mode AD through the simulation; `fd` by central differences "
          "of the same simulation (h = 1e-6 |p|); `fd res.` = r, what that difference "
          "resolves: its distance from the difference with h = 1e-4 |p|, at least the row's "
          "median of them in units of d/dp |p|, plus the rounding 1e-14 |m| / h (an adaptive "
          "integrator's step choices make it far larger than the rounding); `rel. err.` = "
          "max(0, |ad - fd| - r) |p| "
          "/ max(|fd p|, 1e-8 max over the row), as in `tiltopt gradient-check`; elasticity = "
          "p / m dm/dp. Every number in [gradients.csv](gradients.csv).\n\n";
    for (size_t k = 0; k < l->metrics.size(); ++k) {
      md << "### " << l->metrics[k] << " = " << Short(l->metric_values[k], 6) << " "
         << io::MetricUnit(l->metrics[k]) << " (largest rel. err. "
         << Short(l->max_relative_error[k], 2) << ")\n\n"
         << "| parameter | value | d/dp (AD) | d/dp (fd) | fd res. | rel. err. | elasticity |\n"
         << "|---|---|---|---|---|---|---|\n";
      for (size_t j = 0; j < l->params.size(); ++j) {
        md << "| " << Cell(l->params[j]) << (l->by_differences[j] ? " (*)" : "") << " | "
           << Short(l->values[j], 6) << " | " << Short(l->gradient_ad(k, j), 6) << " | "
           << Short(l->gradient_fd(k, j), 6) << " | " << Short(l->fd_resolution(k, j), 2) << " | "
           << Short(l->relative_error(k, j), 2) << " | " << Short(l->elasticity(k, j)) << " |\n";
      }
      md << "\n";
    }
    if (std::find(l->by_differences.begin(), l->by_differences.end(), true) !=
        l->by_differences.end()) {
      md << "(*) by central differences of the simulation (h = 1e-3 |p|; `fd` with h = 3e-3 "
            "|p|), not AD: the periodic gait's period also places its integration "
            "breakpoints, which AD does not see, and moving them jitters "
            "the metrics at the discretization error's level: good to a few % only (see rel. "
            "err.).\n\n";
    }
    if (HasPng(pngs, kTornadoPng)) md << "![tornado](tornado.png)\n\n";
    md << "### Hessian of " << l->objective << "\n\n"
       << "Central differences of the AD gradient (h = 1e-4 |p|), symmetrized "
          "([hessian.csv](hessian.csv)); eigen-decomposition of D H D with D = diag(p), i.e. "
          "in relative parameter changes, so eigenvalues compare across units "
          "([eigen.csv](eigen.csv)). A small eigenvalue is a direction along which the "
          "objective hardly changes: that combination of parameters is poorly determined.\n\n"
       << "| # | eigenvalue | poorly determined | dominant combination |\n|---|---|---|---|\n";
    std::vector<std::string> poor;
    for (int i = 0; i < l->eigenvalues.size(); ++i) {
      md << "| " << i << " | " << Short(l->eigenvalues[i]) << " | "
         << (l->poorly_determined[i] ? "**yes**" : "no") << " | " << Cell(l->combinations[i])
         << " |\n";
      if (l->poorly_determined[i]) poor.push_back("`" + l->combinations[i] + "`");
    }
    if (l->eigenvalues.size() == 0) md << "| - | Hessian not finite | - | - |\n";
    md << "\n"
       << (poor.empty() ? std::string("No eigenvalue is below 1e-3 of the largest: every "
                                      "direction is determined.")
                        : "Poorly determined (|eigenvalue| < 1e-3 of the largest): " +
                              Join(poor, "; ") + ".")
       << "\n\n";
  }
}

// "## One-at-a-time sweeps and margins".
void ReportSweeps(const SensitivityOptions& o, const std::vector<ParameterSweep>* sweeps,
                  const std::vector<std::string>& pngs, std::ostringstream& md) {
  md << "## One-at-a-time sweeps and margins\n\n"
     << "Each parameter alone over +-" << Short(100 * o.span) << " % of its value ("
     << o.sweep_points
     << " points; `sweep_*.csv`). A margin is where, going outward from the nominal value, "
        "the run first stops being ok or (20) / (35)-(40) first fail, refined by 20 "
        "bisection steps ([margins.csv](margins.csv) also has the run and the conditions "
        "separately); `> span` when nothing fails within the span. A `plant.*` parameter "
        "moves the simulated vehicle alone; a `vehicle.*` one moves the controller's model "
        "and, unless its `plant.*` key is set in config.yaml or is a parameter too (then held "
        "at its nominal value), the plant with it: a matched controller.\n\n"
     << "| parameter | nominal | margin down | fails below by | margin up | fails above by |\n"
     << "|---|---|---|---|---|---|\n";
  for (const ParameterSweep& s : *sweeps) {
    md << "| " << Cell(s.param) << " | " << Short(s.nominal, 6) << " | " << MarginText(s.any[0])
       << " | " << Cell(s.any[0].found ? s.any[0].cause : "") << " | " << MarginText(s.any[1])
       << " | " << Cell(s.any[1].found ? s.any[1].cause : "") << " |\n";
  }
  md << "\n";
  for (const ParameterSweep& s : *sweeps) {
    const std::string png = SweepFileStem(s.param) + ".png";
    if (HasPng(pngs, png)) md << "![" << s.param << "](" << png << ")\n";
  }
  md << "\n";
}

// "## Monte Carlo robustness".
void ReportMonteCarlo(const SensitivityOptions& o, const MonteCarloResult* mc,
                      const std::vector<std::string>& pngs, std::ostringstream& md) {
  const double n = static_cast<double>(mc->samples.size());
  md << "## Monte Carlo robustness\n\n"
     << mc->samples.size() << " samples (seed " << o.seed << "; [montecarlo.csv](montecarlo.csv), "
     << "[montecarlo_summary.csv](montecarlo_summary.csv)): " << mc->ok << " ok, " << mc->diverged
     << " diverged (" << Short(100 * mc->diverged / n, 3) << " %), " << mc->singular
     << " singular (" << Short(100 * mc->singular / n, 3) << " %)"
     << (mc->invalid > 0 ? ", " + std::to_string(mc->invalid) + " invalid" : std::string()) << ". "
     << DrawnText(DrawnModel(mc->keys)) << "\n\n";
  if (!mc->causes.empty()) {
    md << "| failure cause | samples |\n|---|---|\n";
    for (const auto& [cause, count] : mc->causes) {
      md << "| " << CauseText(cause) << " | " << count << " |\n";
    }
    md << "\n";
  }
  md << "Statistics over the ok runs.\n\n"
     << "| metric | mean | std | min | p5 | p50 | p95 | max "
        "|\n|---|---|---|---|---|---|---|---|\n";
  for (size_t k = 0; k < mc->metrics.size(); ++k) {
    const MetricStats& s = mc->stats[k];
    md << "| " << mc->metrics[k] << " | " << Short(s.mean) << " | " << Short(s.std) << " | "
       << Short(s.min) << " | " << Short(s.p5) << " | " << Short(s.p50) << " | " << Short(s.p95)
       << " | " << Short(s.max) << " |\n";
  }
  md << "\n";
  for (const std::string& m : mc->metrics) {
    if (HasPng(pngs, "mc_" + m + ".png")) md << "![" << m << "](mc_" << m << ".png)\n";
  }
  md << "\n";
}

std::string Report(const Config& config, const SensitivityOptions& o, const SensitivityResults& r,
                   const std::vector<std::string>& pngs) {
  std::ostringstream md;
  ReportSettings(config, o, md);
  if (r.local != nullptr) ReportLocal(r.local, pngs, md);
  if (r.sweeps != nullptr) ReportSweeps(o, r.sweeps, pngs, md);
  if (r.monte_carlo != nullptr) ReportMonteCarlo(o, r.monte_carlo, pngs, md);
  return md.str();
}

}  // namespace

std::vector<std::string> SensitivityResultFiles() {
  return {kSensitivityReport, io::kConfigFile, kGradientsCsv,         kHessianCsv, kEigenCsv,
          kMarginsCsv,        kMonteCarloCsv,  kMonteCarloSummaryCsv, kTornadoPng};
}

std::string SweepFileStem(const std::string& param) {
  std::string out = "sweep_";
  for (char c : param) {
    if (c == '[') {
      out += '_';
    } else if (c != ']') {
      out += c;
    }
  }
  return out;
}

bool WriteSensitivityReport(const std::string& dir, const Config& config,
                            const SensitivityOptions& o, const SensitivityResults& r,
                            std::vector<std::string>* written, std::vector<std::string>* notes,
                            std::string* error) {
  auto write = [&](const std::string& name, const std::string& text) {
    if (!io::WriteFileAtomic((fs::path(dir) / name).string(), text, error)) return false;
    written->push_back(name);
    return true;
  };
  std::vector<std::string> pngs;
  auto plot = [&](const std::string& name, io::PlotStatus status, const std::string& note) {
    if (status == io::PlotStatus::kWritten) {
      pngs.push_back(name);
      written->push_back(name);
    } else if (!note.empty() && std::find(notes->begin(), notes->end(), note) == notes->end()) {
      notes->push_back(note);
    }
  };
  const bool plots = config.output.plot;
  std::string note;

  if (!io::WriteConfigYaml(dir, config,
                           std::string("written by tiltopt ") + io::TiltoptVersion() +
                               " sensitivity: the analysed config\n",
                           error)) {
    return false;
  }
  written->push_back(io::kConfigFile);

  if (const LocalSensitivity* l = r.local; l && l->ok) {
    if (!write(kGradientsCsv, GradientsCsv(*l)) ||
        !write(kHessianCsv, MatrixCsv(l->params, l->hessian)) || !write(kEigenCsv, EigenCsv(*l))) {
      return false;
    }
    if (plots) {
      note.clear();
      plot(kTornadoPng, TornadoPlot((fs::path(dir) / kTornadoPng).string(), *l, &note), note);
    }
  }
  if (r.sweeps) {
    for (const ParameterSweep& s : *r.sweeps) {
      const std::string stem = SweepFileStem(s.param);
      if (!write(stem + ".csv", SweepCsv(s, o.metrics))) return false;
      if (plots) {
        note.clear();
        plot(stem + ".png",
             SweepPlot((fs::path(dir) / (stem + ".png")).string(), s, o.metrics, &note), note);
      }
    }
    if (!write(kMarginsCsv, MarginsCsv(*r.sweeps))) return false;
  }
  if (const MonteCarloResult* mc = r.monte_carlo) {
    if (!write(kMonteCarloCsv, MonteCarloCsv(*mc)) ||
        !write(kMonteCarloSummaryCsv, MonteCarloSummaryCsv(*mc))) {
      return false;
    }
    if (plots) {
      for (size_t k = 0; k < mc->metrics.size(); ++k) {
        const std::string name = "mc_" + mc->metrics[k] + ".png";
        note.clear();
        plot(name, HistogramPlot((fs::path(dir) / name).string(), *mc, k, &note), note);
      }
    }
  }
  // Last, so a REPORT.md on disk always comes with the files it links to.
  return write(kSensitivityReport, Report(config, o, r, pngs));
}

}  // namespace tiltopt::study
