// tiltopt.simulate, check, sweep, optimize, sensitivity: the commands of the CLI (src/cli/),
// assembled from the same library calls, returning dicts and numpy arrays instead of files.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <array>
#include <filesystem>
#include <sstream>

#include "bindings.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/io/optimize_results.h"
#include "tiltopt/io/problem_io.h"
#include "tiltopt/io/results.h"
#include "tiltopt/opt/multistart.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/verification.h"
#include "tiltopt/solvers/solvers.h"
#include "tiltopt/study/optimize.h"
#include "tiltopt/study/sensitivity.h"
#include "tiltopt/study/sweep.h"

namespace tiltopt::python {
namespace {

py::object Json(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

// trajectory.csv's column names and units, from its header ("t[s]" -> "t", "s").
std::vector<std::pair<std::string, std::string>> TrajectoryColumns() {
  std::vector<std::pair<std::string, std::string>> columns;
  std::stringstream header(io::TrajectoryCsvHeader());
  std::string column;
  while (std::getline(header, column, ',')) {
    const size_t bracket = column.find('[');
    columns.emplace_back(column.substr(0, bracket),
                         column.substr(bracket + 1, column.size() - bracket - 2));
  }
  return columns;
}

struct SimulationResult {
  std::string status, cause;
  py::object summary, trajectory, config;
};

void BindSimulate(py::module_& m) {
  py::class_<SimulationResult>(m, "SimulationResult", "What tiltopt.simulate returns.")
      .def_readonly("status", &SimulationResult::status,
                    "'ok', 'diverged', 'singular' or 'interrupted'.")
      .def_readonly("cause", &SimulationResult::cause, "Why the run stopped early ('' when ok).")
      .def_readonly("summary", &SimulationResult::summary,
                    "The summary.json of the run as a dict (status, t_end, sup_error, ise, ...).")
      .def_readonly("trajectory", &SimulationResult::trajectory,
                    "A dict of numpy arrays named as trajectory.csv's columns (t, X, Y, Z, ..., "
                    "e_X, e_Y, e_Z, roll_r, pitch_r, decoupling_margin), one entry every "
                    "output.interval; None with trajectory=False.")
      .def_readonly("config", &SimulationResult::config, "The resolved tiltopt.Config.")
      .def_property_readonly_static(
          "units",
          [](const py::object&) {
            py::dict units;
            for (const auto& [name, unit] : TrajectoryColumns()) units[py::str(name)] = unit;
            return units;
          },
          "The unit of each trajectory column.")
      .def("__repr__", [](const SimulationResult& r) {
        return "<tiltopt.SimulationResult status=" + r.status +
               " sup_error=" + py::repr(r.summary["sup_error"]).cast<std::string>() + ">";
      });

  m.def(
      "simulate",
      [](const py::object& config, const py::object& set, bool trajectory) {
        const Config c = ResolveConfig(config, set);
        std::vector<std::array<double, io::kTrajectoryColumns>> rows;
        TrajectorySink sink;
        if (trajectory)
          sink = [&rows](const TrajectorySample& s) { rows.push_back(io::TrajectoryRow(s)); };
        RunSummary summary;
        Interruptible run;
        run.Run([&] { summary = Simulate(c, sink, &run.stop()); });

        SimulationResult result{RunStatusName(summary.status), summary.cause,
                                Json(io::SummaryToJson(summary)), py::none(), NewConfig(c)};
        if (trajectory) {
          py::dict columns;
          int j = 0;
          for (const auto& [name, unit] : TrajectoryColumns()) {
            py::array_t<double> column(static_cast<py::ssize_t>(rows.size()));
            auto out = column.mutable_unchecked<1>();
            for (size_t i = 0; i < rows.size(); ++i) out(i) = rows[i][j];
            columns[py::str(name)] = column;
            ++j;
          }
          result.trajectory = columns;
        }
        // Ctrl-C stops the run at its next step: KeyboardInterrupt, with the run so far
        // (status 'interrupted') as its `result`.
        if (run.interrupted()) run.Reraise("result", py::cast(result));
        return result;
      },
      py::arg("config") = py::none(), py::kw_only(), py::arg("set") = py::none(),
      py::arg("trajectory") = true,
      "Simulates one flight, as `tiltopt simulate` (without writing files).\n\n"
      "config: a tiltopt.Config, a dict, a YAML path, or None (the built-in defaults).\n"
      "set: overrides, a list of 'KEY=VALUE' or a dict, applied in order as --set.\n"
      "trajectory: keep the trajectory (numpy arrays) in the result, at most output.max_rows "
      "rows (summary['trajectory_truncated'] when the run reached it).\n\n"
      "A diverged or singular run is a result with that status, not an exception; bad input "
      "raises ValueError with the command's message. The GIL is released while it runs; "
      "Ctrl-C stops it with KeyboardInterrupt, whose `result` is the run so far.");
}

void BindCheck(py::module_& m) {
  m.def(
      "check",
      [](const py::object& config, const py::object& set) {
        const Config c = ResolveConfig(config, set);
        CheckReport report;
        Interruptible run;
        run.Run([&] { report = CheckConditions(c); });
        if (run.interrupted()) run.Reraise();
        return Json(io::CheckReportToJson(report));
      },
      py::arg("config") = py::none(), py::kw_only(), py::arg("set") = py::none(),
      "Checks the invertibility condition (20) over the gait's tilt range and the "
      "Routh-Hurwitz conditions (35)-(40) per axis, as `tiltopt check --json`: the same dict "
      "(all_hold; failed, e.g. '(38) k1*k2 - k3 > 0 on roll'; invertibility; axes).");
}

// params={key: SPEC or [values]} as sweep parameters, in the dict's order.
std::vector<study::SweepParameter> SweepParameters(const py::dict& params) {
  std::vector<study::SweepParameter> out;
  if (params.empty()) throw py::value_error("--param: give at least one key to sweep");
  for (const auto& [k, v] : params) {
    const std::string key = py::str(k).cast<std::string>();
    study::SweepParameter p;
    if (py::isinstance<py::str>(v)) {
      std::string error;
      if (!study::ParseSweepParameter(key + "=" + v.cast<std::string>(), &p, &error)) {
        throw py::value_error("--param: " + error);
      }
    } else {
      p.key = key;
      const py::object values = py::module_::import("numpy").attr("ndarray");
      const py::object items =
          py::isinstance(v, values) ? v.attr("tolist")() : py::reinterpret_borrow<py::object>(v);
      for (const py::handle& item : items) p.values.push_back(ToYaml(item));
    }
    out.push_back(std::move(p));
  }
  return out;
}

// Rows of one sweep (dicts with the same keys, at least one) as a numpy record array.
py::object RecordArray(const py::list& rows) {
  const py::module_ numpy = py::module_::import("numpy");
  py::list arrays, names;
  for (const auto& [key, first] : rows[0].cast<py::dict>()) {
    py::list column;
    for (const py::handle& row : rows) column.append(row[key]);
    arrays.append(numpy.attr("asarray")(column));
    names.append(key);
  }
  return numpy.attr("rec").attr("fromarrays")(arrays, py::arg("names") = names);
}

void BindSweep(py::module_& m) {
  m.def(
      "sweep",
      [](const py::object& config, const py::dict& params, const py::object& set, int jobs,
         bool as_array) {
        const std::vector<study::SweepParameter> parameters = SweepParameters(params);
        // A path is swept as the CLI sweeps CONFIG; any other config as every key of it
        // given as an override, so each point goes through the same strict loader.
        std::string path;
        std::vector<std::string> overrides;
        if (py::isinstance<py::str>(config) || py::hasattr(config, "__fspath__")) {
          path = PathArgument(config);
          overrides = Overrides(set);
        } else if (!config.is_none()) {
          overrides = AsOverrides(ResolveConfig(config, py::none()));
          for (const std::string& o : Overrides(set)) overrides.push_back(o);
        } else {
          overrides = Overrides(set);
        }
        std::vector<study::SweepPoint> points;
        io::ConfigError error;
        if (!study::ExpandSweep(path, overrides, parameters, &points, &error)) {
          throw py::value_error(study::DescribeSweepError(error, parameters));
        }
        // Ctrl-C stops every running point at its next step, and the points not yet started
        // at their first: each ends 'interrupted' (points that had ended keep their rows).
        Interruptible run;
        run.Run([&] { study::RunSweep(&points, jobs, nullptr, &run.stop()); });

        const std::vector<std::string> columns =
            study::SweepMetricColumns(study::DefaultSweepMetrics());
        py::list rows;
        for (const study::SweepPoint& p : points) {
          py::dict row;
          for (const study::SweepParameter& q : parameters)
            row[py::str(q.key)] = ConfigValue(p.config, q.key);
          row["status"] = RunStatusName(p.summary.status);
          for (const std::string& c : columns) {
            double value = 0.0;
            study::SweepMetricValue(p.summary, c, &value);
            row[py::str(c)] = value;
          }
          rows.append(row);
        }
        if (run.interrupted())
          run.Reraise("result", as_array ? RecordArray(rows) : py::object(rows));
        if (!as_array) return py::object(rows);
        return RecordArray(rows);
      },
      py::arg("config") = py::none(), py::kw_only(), py::arg("params"), py::arg("set") = py::none(),
      py::arg("jobs") = 0, py::arg("as_array") = false,
      "Simulates the full grid of one or more swept keys in parallel, as `tiltopt sweep`.\n\n"
      "params: {key: values}, values a SPEC as for --param ('0.5:0.5:6', "
      "'conventional,modified') or a list ([0.5, 1, 2], [[60, 60, 60], [30, 30, 30]]); "
      "several keys make a grid, the first varying slowest.\n"
      "jobs: threads (0: one per hardware thread); the rows do not depend on it.\n"
      "Returns the rows of sweep.csv: a list of dicts (the swept keys' values, 'status', "
      "every summary metric but wall_time_s), or with as_array=True a numpy record array. A "
      "diverged point is a row; bad input raises ValueError with the command's message. "
      "Ctrl-C stops every point at its next step and raises KeyboardInterrupt, with the rows "
      "so far as its `result` (the points it stopped: status 'interrupted').");
}

std::string Fspath(const py::object& path) { return PathArgument(path); }

struct OptimizeResult {
  std::string status;
  bool feasible = false;
  py::object summary, best_config, history;
};

// history.csv as columns: numpy arrays named as its header (parameters in their own units,
// as ParameterValues gives them), `ok` as bools and `status` as a list of strings.
py::dict HistoryColumns(const opt::TiltrotorProblem& problem, const opt::MultiStartResult& result) {
  const std::vector<std::string> names = problem.variable_names();
  const std::vector<std::string> constraints = problem.constraint_names();
  const auto n = static_cast<py::ssize_t>(result.history.size());
  py::array_t<long> evaluation(n), start(n);
  py::array_t<bool> ok(n);
  py::array_t<double> objective(n);
  std::vector<py::array_t<double>> values, g;  // one buffer per column
  for (size_t j = 0; j < names.size(); ++j) values.emplace_back(n);
  for (size_t j = 0; j < constraints.size(); ++j) g.emplace_back(n);
  py::list status;
  for (py::ssize_t i = 0; i < n; ++i) {
    const opt::EvaluationRecord& r = result.history[static_cast<size_t>(i)];
    evaluation.mutable_at(i) = i + 1;
    start.mutable_at(i) = r.start;
    ok.mutable_at(i) = r.ok;
    objective.mutable_at(i) = r.objective;
    const Eigen::VectorXd p = problem.ParameterValues(r.x);
    for (size_t j = 0; j < values.size(); ++j)
      values[j].mutable_at(i) = p[static_cast<Eigen::Index>(j)];
    for (size_t j = 0; j < g.size(); ++j)
      g[j].mutable_at(i) = r.constraints[static_cast<Eigen::Index>(j)];
    status.append(r.status);
  }
  py::dict columns;
  columns["evaluation"] = evaluation;
  columns["start"] = start;
  for (size_t j = 0; j < names.size(); ++j) columns[py::str(names[j])] = values[j];
  columns["objective"] = objective;
  for (size_t j = 0; j < constraints.size(); ++j) columns[py::str(constraints[j])] = g[j];
  columns["ok"] = ok;
  columns["status"] = status;
  return columns;
}

// The problem argument of optimize (a path, a dict or None), loaded with `set` applied;
// raises ValueError with the command's message.
io::OptimizationProblem LoadProblemArgument(const py::object& problem, const py::object& set) {
  io::OptimizationProblem loaded;
  io::ConfigError error;
  const std::vector<std::string> overrides = Overrides(set);
  bool ok = false;
  if (py::isinstance<py::dict>(problem)) {
    ok = io::LoadProblemFromString(ToYaml(problem), "<dict>",
                                   std::filesystem::current_path().string(), overrides,
                                   solvers::SolverCatalog(), &loaded, &error);
    if (!ok && error.file == "<dict>") error.line = 0;
  } else {
    ok = io::LoadProblem(Fspath(problem), overrides, solvers::SolverCatalog(), &loaded, &error);
  }
  if (!ok) ThrowConfigError(error);
  return loaded;
}

// The output directory claimed as the command claims it (io::OutputDirClaim: refused, made,
// locked): ValueError when it holds results and not force, or another tiltopt writes there;
// OSError when it cannot be made.
void ClaimDirOrRaise(const std::string& dir, bool force, const std::vector<std::string>& files,
                     io::OutputDirClaim* claim) {
  std::string why;
  const io::OutputDirStatus status = claim->Claim(dir, force, files, &why);
  if (status == io::OutputDirStatus::kRefused) throw py::value_error(why);
  if (status == io::OutputDirStatus::kFailed) {
    PyErr_SetString(PyExc_OSError, why.c_str());
    throw py::error_already_set();
  }
}

// tiltopt.optimize: the command's run (study::OptimizeRun), with Ctrl-C and the GIL released.
OptimizeResult Optimize(const py::object& problem, const py::object& set, int jobs,
                        const py::object& out, bool force) {
  const io::OptimizationProblem loaded = LoadProblemArgument(problem, set);
  const std::string dir = Fspath(out);
  // With what an earlier run recorded there (another problem's best_SCENARIO.yaml): refused
  // without force, removed with it.
  const std::vector<std::string> files =
      dir.empty() ? std::vector<std::string>()
                  : io::WithEarlierResults(dir, io::OptimizeResultFiles(loaded.spec));
  io::OutputDirClaim claim;  // released as this returns or raises
  if (!dir.empty()) ClaimDirOrRaise(dir, force, files, &claim);

  const std::unique_ptr<opt::Solver> solver = solvers::MakeSolver(loaded.backend);
  Interruptible interruptible;
  study::OptimizeRun run(loaded, jobs, &interruptible.stop());
  interruptible.Run([&] {
    run.Solve(*solver);
    run.Finish();
  });
  study::OptimizeFiles files_out;
  if (!dir.empty()) {
    files_out = run.Write(dir, files);
    // A warning, as the command's: the results are written.
    if (!files_out.unrecorded.empty() &&
        PyErr_WarnEx(PyExc_RuntimeWarning, files_out.unrecorded.c_str(), 1) != 0) {
      throw py::error_already_set();
    }
  }
  const opt::Verification* verified = run.verification();
  OptimizeResult r;
  r.status = opt::TerminationStatusName(run.result().summary.status);
  r.feasible = run.result().summary.feasible;
  r.summary = Json(run.SummaryJson());
  r.best_config =
      run.point().size() > 0 ? NewConfig(run.problem().ConfigsAt(run.point())[0]) : py::none();
  r.history = HistoryColumns(run.problem(), run.result());
  if (interruptible.interrupted()) interruptible.Reraise("result", py::cast(r));
  // As the command's WARNING line: a design less robust than its start, or one that flies
  // only through the problem's integration error.
  if (verified != nullptr && !verified->warning.empty() &&
      PyErr_WarnEx(PyExc_RuntimeWarning, ("tiltopt.optimize: " + verified->warning).c_str(), 1) !=
          0) {
    throw py::error_already_set();
  }
  if (!files_out.ok) {
    PyErr_SetString(PyExc_OSError, files_out.error.c_str());
    throw py::error_already_set();
  }
  return r;
}

void BindOptimize(py::module_& m) {
  py::class_<OptimizeResult>(m, "OptimizeResult",
                             "What tiltopt.optimize returns; unpacks as (summary, best_config).")
      .def_readonly(
          "status", &OptimizeResult::status,
          "'converged', 'converged_acceptable' (Ipopt's acceptable level), 'max_evaluations', "
          "'max_time', 'interrupted', ...")
      .def_readonly("feasible", &OptimizeResult::feasible, "The best point meets every constraint.")
      .def_readonly("summary", &OptimizeResult::summary, "The optimize summary.json as a dict.")
      .def_readonly("best_config", &OptimizeResult::best_config,
                    "The first scenario's config at the best point (best.yaml).")
      .def_readonly("history", &OptimizeResult::history,
                    "history.csv as a dict of columns (numpy arrays; 'status' a list): "
                    "evaluation, start, the parameters, objective, the constraints, ok, status.")
      .def("__iter__",
           [](const OptimizeResult& r) {
             return py::iter(py::make_tuple(r.summary, r.best_config));
           })
      .def("__repr__", [](const OptimizeResult& r) {
        return "<tiltopt.OptimizeResult status=" + r.status +
               " best_objective=" + py::repr(r.summary["best_objective"]).cast<std::string>() + ">";
      });

  m.def("optimize", &Optimize, py::arg("problem") = py::none(), py::kw_only(),
        py::arg("set") = py::none(), py::arg("jobs") = 0, py::arg("out") = py::none(),
        py::arg("force") = false,
        "Tunes the free parameters of a problem, as `tiltopt optimize`.\n\n"
        "problem: a problem YAML path (problems/*.yaml), a dict with the same keys, or None "
        "(the built-in problems/default.yaml); a relative `base:` in a dict is taken from the "
        "working directory.\n"
        "set: problem overrides by dot path, e.g. ['solver.max_evaluations=20'].\n"
        "jobs: threads (0: one per core) for the multi-start's starts, each start's sampled "
        "plants and the held-out verification; results do not depend on it.\n"
        "out: a directory for best.yaml, history.csv, summary.json, convergence.png, claimed as "
        "the command claims it: refused if it holds results (unless force=True) or another "
        "tiltopt is writing there.\n"
        "After the solve, as the command, it flies the initial and the best point on the "
        "problem's held-out plants (verify:) and both nominal flights under the reference "
        "integrator: summary['verification'] (absent with verify.samples: 0); a RuntimeWarning "
        "when the best point is less robust than the initial one or flies only through the "
        "problem's integration error (summary['verification']['warning']).\n"
        "Returns an OptimizeResult, which unpacks as (summary, best_config); its .history holds "
        "every evaluation (history.csv's columns). Ctrl-C stops the solver and the runs of its "
        "evaluation at once: out is written with the best point so far (no held-out flights) "
        "and KeyboardInterrupt is raised with that OptimizeResult as its .result.");
}

py::dict BoundaryDict(const study::Boundary& b) {
  py::dict d;
  d["found"] = b.found;
  d["value"] = b.value;
  d["margin"] = b.margin;
  d["cause"] = b.cause;
  return d;
}

py::dict LocalDict(const study::LocalSensitivity& l) {
  py::dict d;
  d["ok"] = l.ok;
  d["status"] = l.status;
  d["values"] = l.values;
  d["metric_values"] = l.metric_values;
  d["gradient"] = l.gradient_ad;
  d["by_differences"] = l.by_differences;
  d["gradient_fd"] = l.gradient_fd;
  d["fd_resolution"] = l.fd_resolution;
  d["relative_error"] = l.relative_error;
  d["elasticity"] = l.elasticity;
  d["hessian"] = l.hessian;
  d["scaled_hessian"] = l.scaled_hessian;
  d["eigenvalues"] = l.eigenvalues;
  d["eigenvectors"] = l.eigenvectors;
  d["poorly_determined"] = l.poorly_determined;
  d["combinations"] = l.combinations;
  return d;
}

py::list SweepsList(const std::vector<study::ParameterSweep>& sweeps,
                    const std::vector<std::string>& metrics) {
  py::list out;
  for (const study::ParameterSweep& s : sweeps) {
    py::dict d;
    d["param"] = s.param;
    d["nominal"] = s.nominal;
    d["nominal_good"] = s.nominal_good;
    Eigen::VectorXd values(s.samples.size());
    Eigen::MatrixXd metric_values(s.samples.size(), metrics.size());
    py::list status, invertibility, routh;
    for (size_t i = 0; i < s.samples.size(); ++i) {
      values[i] = s.samples[i].value;
      for (size_t j = 0; j < metrics.size(); ++j) metric_values(i, j) = s.samples[i].metrics[j];
      status.append(s.samples[i].status);
      invertibility.append(s.samples[i].invertibility);
      routh.append(s.samples[i].routh);
    }
    d["values"] = values;
    d["status"] = status;
    d["invertibility"] = invertibility;
    d["routh"] = routh;
    d["metrics"] = metric_values;
    for (const char* kind : {"any", "run", "conditions"}) {
      const study::Boundary* b = std::string(kind) == "any"   ? s.any
                                 : std::string(kind) == "run" ? s.run
                                                              : s.conditions;
      d[kind] = py::make_tuple(BoundaryDict(b[0]), BoundaryDict(b[1]));
    }
    out.append(d);
  }
  return out;
}

py::dict MonteCarloDict(const study::MonteCarloResult& mc) {
  py::dict d;
  d["keys"] = mc.keys;
  Eigen::MatrixXd values(mc.samples.size(), mc.keys.size());
  Eigen::MatrixXd metrics(mc.samples.size(), mc.metrics.size());
  py::list status;
  for (size_t i = 0; i < mc.samples.size(); ++i) {
    for (size_t j = 0; j < mc.keys.size(); ++j) values(i, j) = mc.samples[i].values[j];
    for (size_t j = 0; j < mc.metrics.size(); ++j) metrics(i, j) = mc.samples[i].metrics[j];
    status.append(mc.samples[i].status);
  }
  d["values"] = values;
  d["metrics"] = metrics;
  d["status"] = status;
  py::dict stats;
  for (size_t j = 0; j < mc.metrics.size(); ++j) {
    const study::MetricStats& s = mc.stats[j];
    py::dict e;
    e["count"] = s.count;
    e["mean"] = s.mean;
    e["std"] = s.std;
    e["min"] = s.min;
    e["p5"] = s.p5;
    e["p50"] = s.p50;
    e["p95"] = s.p95;
    e["max"] = s.max;
    stats[py::str(mc.metrics[j])] = e;
  }
  d["stats"] = stats;
  d["ok"] = mc.ok;
  d["diverged"] = mc.diverged;
  d["singular"] = mc.singular;
  d["invalid"] = mc.invalid;
  return d;
}

std::vector<study::Distribution> Distributions(const py::object& dists) {
  std::vector<std::string> texts;
  if (py::isinstance<py::dict>(dists)) {
    for (const auto& [k, v] : dists.cast<py::dict>()) {
      texts.push_back(py::str(k).cast<std::string>() + "=" + py::str(v).cast<std::string>());
    }
  } else if (!dists.is_none()) {
    texts = dists.cast<std::vector<std::string>>();
  }
  std::vector<study::Distribution> out;
  for (const std::string& text : texts) {
    study::Distribution d;
    std::string error;
    if (!study::ParseDistribution(text, &d, &error)) throw py::value_error("--dist: " + error);
    out.push_back(d);
  }
  return out;
}

void BindSensitivity(py::module_& m) {
  m.def(
      "sensitivity",
      [](const py::object& config, const py::object& set, const py::object& params,
         const py::object& metrics, const std::string& objective, double span, int points,
         int samples, uint64_t seed, const py::object& dists, int jobs, bool local, bool sweeps,
         bool monte_carlo) {
        const Config c = ResolveConfig(config, set);
        study::SensitivityOptions o;
        if (!params.is_none()) o.params = params.cast<std::vector<std::string>>();
        if (!metrics.is_none()) o.metrics = metrics.cast<std::vector<std::string>>();
        o.objective = objective;
        o.span = span;
        o.sweep_points = points;
        o.mc_samples = samples;
        o.seed = seed;
        o.jobs = jobs;
        o.distributions = Distributions(dists);
        std::string error;
        if (!study::ResolveSensitivityOptions(c, &o, &error)) throw py::value_error(error);

        study::LocalSensitivity local_result;
        std::vector<study::ParameterSweep> sweep_result;
        study::MonteCarloResult mc_result;
        // Ctrl-C ends every run of the analysis at its next step; what they had found is
        // then meaningless (SensitivityOptions::stop), so the KeyboardInterrupt carries none.
        Interruptible run;
        o.stop = &run.stop();
        run.Run([&] {
          if (local && !run.stop()) local_result = study::ComputeLocal(c, o);
          if (sweeps && !run.stop()) sweep_result = study::ComputeSweeps(c, o);
          if (monte_carlo && !run.stop()) mc_result = study::ComputeMonteCarlo(c, o);
        });
        if (run.interrupted()) run.Reraise();
        py::dict d;
        d["params"] = o.params;
        d["metrics"] = o.metrics;
        d["objective"] = o.objective;
        d["local"] = local ? py::object(LocalDict(local_result)) : py::none();
        d["sweeps"] = sweeps ? py::object(SweepsList(sweep_result, o.metrics)) : py::none();
        d["monte_carlo"] = monte_carlo ? py::object(MonteCarloDict(mc_result)) : py::none();
        return d;
      },
      py::arg("config") = py::none(), py::kw_only(), py::arg("set") = py::none(),
      py::arg("params") = py::none(), py::arg("metrics") = py::none(), py::arg("objective") = "",
      py::arg("span") = 0.5, py::arg("points") = 21, py::arg("samples") = 200, py::arg("seed") = 1,
      py::arg("dists") = py::none(), py::arg("jobs") = 0, py::arg("local") = true,
      py::arg("sweeps") = true, py::arg("monte_carlo") = true,
      "How fragile a design is, as `tiltopt sensitivity` (without the report files).\n\n"
      "params, metrics: lists as --params/--metrics (None: the defaults); objective: the "
      "metric whose Hessian is decomposed; span, points: the one-at-a-time sweeps; samples, "
      "seed, dists (a list of 'KEY=normal:MEAN:SD' etc. or a dict {key: spec}): the Monte "
      "Carlo; local, sweeps, monte_carlo: which analyses to run.\n"
      "Returns a dict: params, metrics, objective, and 'local' (gradient by AD and by "
      "differences, elasticity, hessian, eigen-decomposition: numpy arrays with a row per "
      "metric or parameter), 'sweeps' (per parameter: values, status, metrics, boundaries "
      "'any', 'run', 'conditions' as (down, up)) and 'monte_carlo' (values, metrics, status, "
      "stats per metric), each None when skipped. Ctrl-C ends every run at once and raises "
      "KeyboardInterrupt.");
}

}  // namespace

void BindCommands(py::module_& m) {
  BindSimulate(m);
  BindCheck(m);
  BindSweep(m);
  BindOptimize(m);
  BindSensitivity(m);
}

}  // namespace tiltopt::python
