// End-to-end tests of `tiltopt optimize` and `tiltopt gradient-check`: each runs the real
// binary in a fresh temporary directory. The default problem takes about a second.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "support/json_util.h"
#include "support/test_util.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::ReadFile;
using tiltopt::testing::ReadJson;
using tiltopt::testing::RunCommand;
using tiltopt::testing::ShellQuote;
using tiltopt::testing::TempDir;
using tiltopt::testing::Tiltopt;
using tiltopt::testing::WriteFile;
using Json = nlohmann::json;

// A shipped problem's file, problems/NAME.yaml, quoted for a command line.
std::string ShippedProblemArg(const std::string& name) {
  return ShellQuote((fs::path(TILTOPT_SOURCE_DIR) / "problems" / (name + ".yaml")).string());
}

// Bad problem files: exit 2, the file, line and key named, nothing written.
struct BadProblem {
  const char* name;
  const char* yaml;
  const char* location;  // "FILE:LINE: key 'KEY'" without the directory
  const char* message;
};

class OptimizeBadProblem : public ::testing::TestWithParam<BadProblem> {};

TEST_P(OptimizeBadProblem, ExitsTwoNamingFileLineAndKey) {
  const BadProblem& b = GetParam();
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("bad.yaml"), b.yaml));
  const CommandResult r = Tiltopt("optimize bad.yaml --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr(b.location)) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr(b.message)) << Describe(r);
  EXPECT_FALSE(fs::exists(tmp.Path("out"))) << "nothing may be written";
}

INSTANTIATE_TEST_SUITE_P(
    Cases, OptimizeBadProblem,
    ::testing::Values(BadProblem{"UnknownPath",
                                 "parameters:\n  - path: controller.attitude.k9[0]\n    lower: 1\n"
                                 "    upper: 2\nobjective: [{metric: ise}]\n",
                                 "bad.yaml:2: key 'parameters[0].path'", "unknown parameter path"},
                      BadProblem{"EmptyBounds",
                                 "parameters:\n  - path: gait.period\n    lower: 3\n    upper: 1\n"
                                 "objective: [{metric: ise}]\n",
                                 "bad.yaml:4: key 'parameters[0].upper'", "empty bounds"},
                      BadProblem{"InitialOutside",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "    initial: 7\nobjective: [{metric: ise}]\n",
                                 "bad.yaml:5: key 'parameters[0].initial'", "outside the bounds"},
                      BadProblem{"UnknownAlgorithm",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "objective: [{metric: ise}]\nsolver:\n  algorithm: cobila\n",
                                 "bad.yaml:7: key 'solver.algorithm'", "did you mean 'cobyla'?"},
                      BadProblem{"UnknownKey",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "objective: [{metric: ise}]\nsolver:\n  max_evaluation: 3\n",
                                 "bad.yaml:7: key 'solver.max_evaluation'",
                                 "did you mean 'solver.max_evaluations'?"},
                      BadProblem{"UnknownDistributionKey",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "objective: [{metric: ise}]\nuncertainty:\n  samples: 2\n"
                                 "  distributions:\n    vehicle.mas: normal_rel:0.05\n",
                                 "bad.yaml:9: key 'uncertainty.distributions.vehicle.mas'",
                                 "did you mean 'vehicle.mass'?"},
                      BadProblem{"BadDistributionSpec",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "objective: [{metric: ise}]\nverify:\n"
                                 "  distributions:\n    vehicle.mass: uniform:2:1\n",
                                 "bad.yaml:8: key 'verify.distributions.vehicle.mass'",
                                 "uniform needs LO < HI"},
                      BadProblem{"BadAggregate",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "objective: [{metric: ise}]\nuncertainty: {aggregate: cvar:1}\n",
                                 "bad.yaml:6: key 'uncertainty.aggregate'", "cvar:ALPHA"},
                      BadProblem{"CeresWithConstraints",
                                 "parameters:\n  - path: gait.period\n    lower: 1\n    upper: 3\n"
                                 "objective: [{metric: ise}]\nsolver: {backend: ceres}\n",
                                 "bad.yaml:6: key 'solver.backend'",
                                 "constraint rows (invertibility, routh, run_ok)"}),
    [](const ::testing::TestParamInfo<BadProblem>& info) { return info.param.name; });

TEST(OptimizeCommand, BadSetAndMissingFileExitTwo) {
  TempDir tmp;
  CommandResult r = Tiltopt("optimize --set solver.backend=nlop --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("--set: key 'solver.backend'"));
  EXPECT_THAT(r.err, HasSubstr("did you mean 'nlopt'?"));
  r = Tiltopt("optimize missing.yaml --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

// The default problem (problems/default.yaml: the attitude gains on the line with the
// continuous cat trot, on the nominal and 16 sampled plants, plant.*) with its own solver
// (SLSQP):
// it converges (exit 0) to a point whose nominal objective, computed independently by
// `tiltopt simulate` of best.yaml, is at least 30 % below the default gains'; every
// constraint holds; on the 200 held-out plants the result ends ok on at least 99 % and on
// at least as many as the default gains; and its nominal flight passes the integration check.
TEST(OptimizeCommand, DefaultProblemIsThirtyPercentBetterAndAsRobust) {
  TempDir tmp;
  const CommandResult r = Tiltopt("optimize --out out", tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_EQ(r.err, "");  // not a terminal: no progress
  for (const char* f : {"best.yaml", "history.csv", "summary.json"}) {
    EXPECT_TRUE(fs::exists(tmp.Path(std::string("out/") + f))) << f;
  }
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  ASSERT_TRUE(s.is_object());
  EXPECT_TRUE(s["feasible"].get<bool>());
  EXPECT_EQ(s["solver"], "nlopt");
  EXPECT_EQ(s["algorithm"], "slsqp");
  EXPECT_EQ(s["status"], "converged");
  std::map<std::string, double> slacks;
  for (const auto& [name, value] : s["constraints"].items()) {
    ASSERT_TRUE(value.is_number()) << name;
    const Json& bounds = s["constraint_bounds"][name];
    double slack = INFINITY;
    if (bounds[0].is_number()) {
      // The problem's solver.constraint_tol (1e-5) on the active rows.
      EXPECT_GE(value.get<double>(), bounds[0].get<double>() - 1e-5) << name;
      slack = value.get<double>() - bounds[0].get<double>();
    }
    if (bounds[1].is_number()) {
      EXPECT_LE(value.get<double>(), bounds[1].get<double>()) << name;
      slack = std::min(slack, bounds[1].get<double>() - value.get<double>());
    }
    slacks[name] = slack;
  }
  // The console names a tightest row (roll and pitch tie: their gains are tied); a negative
  // slack (SLSQP ends on the damping bound from below, measured -2.4e-6) is said to be within
  // the tolerance, a positive one is not.
  double tightest_slack = INFINITY;
  for (const auto& [name, slack] : slacks) tightest_slack = std::min(tightest_slack, slack);
  const std::string prefix = "all 30 satisfied; tightest ";
  const size_t at = r.out.find(prefix);
  ASSERT_NE(at, std::string::npos) << r.out;
  const size_t name_begin = at + prefix.size();
  const std::string printed = r.out.substr(name_begin, r.out.find(' ', name_begin) - name_begin);
  ASSERT_EQ(slacks.count(printed), 1u) << printed;
  EXPECT_EQ(slacks[printed], tightest_slack) << printed;
  EXPECT_EQ(r.out.find("within solver.constraint_tol 1e-05)") != std::string::npos,
            tightest_slack < 0)
      << r.out;
  // Two run-health rows, the rotor-acceleration bound, (20), 20 Routh rows ((35)-(38) on
  // four axes, (39)-(40) on two) and 6 pole damping rows.
  EXPECT_EQ(s["constraints"].size(), 30u);
  // The samples move the plant only: the controller keeps its nominal model.
  EXPECT_EQ(s["uncertainty"]["samples"], 16);
  for (const auto& [key, spec] : s["uncertainty"]["distributions"].items()) {
    EXPECT_EQ(key.rfind("plant.", 0), 0u) << key;
  }

  // The default gains' nominal objective, independently: the same flight, default gains.
  const CommandResult base = Tiltopt(
      "simulate --set gait.type=cat_trot_continuous --set gait.amplitude=0.65 "
      "--set gait.period=2 --set controller.decoupler=modified --set reference.type=line "
      "--set sim.duration=30 --set sim.settle_time=10 --set output.plot=false --out base",
      tmp.path());
  ASSERT_EQ(base.exit_code, 0) << Describe(base);
  const double default_ise = ReadJson(tmp.Path("base/summary.json"))["ise"].get<double>();

  // best.yaml is a complete config: simulate and check accept it as is.
  const CommandResult again = Tiltopt("simulate out/best.yaml --out again", tmp.path());
  ASSERT_EQ(again.exit_code, 0) << Describe(again);
  const double nominal = ReadJson(tmp.Path("again/summary.json"))["ise"].get<double>();
  EXPECT_LE(nominal, 0.7 * default_ise) << "best " << nominal << ", default gains " << default_ise;
  EXPECT_NEAR(s["scenarios"]["line"]["ise"].get<double>(), nominal, 1e-9 * nominal);
  const CommandResult check = Tiltopt("check out/best.yaml", tmp.path());
  EXPECT_EQ(check.exit_code, 0) << Describe(check);

  const Json& v = s["verification"];
  ASSERT_EQ(v["samples"], 200);
  const double initial_ok = v["initial"]["ok_fraction"].get<double>();
  const double best_ok = v["best"]["ok_fraction"].get<double>();
  EXPECT_GE(best_ok, 0.99);
  EXPECT_GE(best_ok, initial_ok);
  EXPECT_TRUE(v["warning"].is_null());
  // And the result's nominal flight, integrated again by dopri5 at the check's tolerances,
  // ends ok with its ise within 1 % (the warning's threshold) of the problem's rk4 value.
  const Json& refined = v["integration"]["best"];
  EXPECT_EQ(refined["status"], "ok") << v["integration"].dump();
  EXPECT_NEAR(refined["ise"]["refined"].get<double>(), nominal, 0.01 * nominal);
  EXPECT_THAT(r.out, HasSubstr("integration  nominal plant under dopri5"));

  // Existing results are refused without --force.
  const CommandResult refused = Tiltopt("optimize --out out", tmp.path());
  EXPECT_EQ(refused.exit_code, 2) << Describe(refused);
  EXPECT_THAT(refused.err, HasSubstr("--force"));
}

// Ipopt on the default problem converges (Solve_Succeeded, exit 0) to a feasible point
// within the problem's own budget of 100 evaluations (it takes 24), and that point flies:
// its nominal flight passes the integration check (dopri5). Without the problem's bound on
// the rotor acceleration Ipopt converged to a point (10.3461, README) whose start-up
// transient the 5 ms rk4 step does not resolve: it ends singular under dopri5. (When failed
// runs reached Ipopt as penalty values instead of evaluation errors, it wandered among
// failing points and needed 256 evaluations on the problem of that day.) One held-out
// plant: the verification, and with it the integration check, at its least cost.
TEST(OptimizeCommand, IpoptConvergesOnTheDefaultProblem) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("optimize --set solver.backend=ipopt --set verify.samples=1 --out out", tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  EXPECT_EQ(s["status"], "converged") << s["message"];
  EXPECT_EQ(s["message"], "Solve_Succeeded");
  EXPECT_TRUE(s["feasible"].get<bool>());
  EXPECT_LE(s["evaluations"].get<int>(), 100);
  // The mean over 17 plants is dominated by the mismatched plants' offsets, which the
  // attitude gains cannot remove: at least 5 % lower (SLSQP: 10.3 %, Ipopt: 10.1 %).
  EXPECT_LT(s["best_objective"].get<double>(), 0.95 * s["initial_objective"].get<double>());
  const Json& refined = s["verification"]["integration"]["best"];
  EXPECT_EQ(refined["status_as_posed"], "ok");
  EXPECT_EQ(refined["status"], "ok") << s["verification"].dump();
  EXPECT_LT(refined["worst_relative_difference"].get<double>(), 0.01);
}

// Ipopt's acceptable-level stop reaches the command's status and exit code. On
// gait_tilt_rate.yaml (where Ipopt converges, Solve_Succeeded in 31 evaluations) with
// tol = ftol_rel = 1e-30, which no iterate can meet in double precision, only Ipopt's
// acceptable heuristic (here: 3 successive iterations with a scaled optimality error
// below 1e-2) can end the solve before the 80-evaluation limit; it is reported as
// converged_acceptable, exit 0, with the feasible best point.
TEST(OptimizeCommand, IpoptAcceptableLevelIsReportedAndExitsZero) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("optimize " + ShippedProblemArg("gait_tilt_rate") +
                  " --set solver.backend=ipopt --set solver.multistart=1"
                  " --set solver.ftol_rel=1e-30 --set solver.acceptable_tol=1e-2"
                  " --set solver.acceptable_iter=3 --set verify.samples=0"
                  " --out out",
              tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("converged_acceptable"));
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  EXPECT_EQ(s["status"], "converged_acceptable") << s["message"];
  EXPECT_EQ(s["message"], "Solved_To_Acceptable_Level");
  EXPECT_TRUE(s["feasible"].get<bool>());
  EXPECT_LT(s["evaluations"].get<int>(), 80);
}

// The two gradient solvers on the two gait problems, from each problem's first start (the
// held-out run off): each converges, exit 0, to a feasible point within 1e-5 relative of the
// problem's best known value (README: every converged start of Ipopt, SLSQP and COBYLA ends
// there; the solvers' tolerances, ftol_rel 1e-6 and Ipopt's tol 1e-8, on optima this flat
// put their ends within 3e-8 relative of each other). Measured 2026-12-25: gait_tilt_rate
// SLSQP FTOL_REACHED in 8 evaluations, Ipopt Solve_Succeeded in 16; gait_shape SLSQP
// FTOL_REACHED in 10, Ipopt Solve_Succeeded in 25. With gait_shape's objective back at
// sup_error (its tie at the optimum is a kink) Ipopt reaches 0.061275 after 21 evaluations
// and never converges: it stops at this test's 60-evaluation budget.
struct GaitProblemRun {
  const char* problem;
  const char* solver;  // the test's name
  const char* solver_args;
  double best_known;
};

void PrintTo(const GaitProblemRun& run, std::ostream* os) {
  *os << run.problem << " with " << run.solver;
}

class GradientSolverOnGaitProblem : public ::testing::TestWithParam<GaitProblemRun> {};

TEST_P(GradientSolverOnGaitProblem, ConvergesToTheBestKnownValue) {
  const GaitProblemRun& run = GetParam();
  TempDir tmp;
  const CommandResult r =
      Tiltopt("optimize " + ShippedProblemArg(run.problem) + " " + run.solver_args +
                  " --set solver.multistart=1"
                  " --set solver.max_evaluations=60 --set verify.samples=0"
                  " --out out",
              tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  EXPECT_EQ(s["status"], "converged") << s["message"];
  EXPECT_TRUE(s["feasible"].get<bool>());
  EXPECT_NEAR(s["best_objective"].get<double>(), run.best_known, 1e-5 * run.best_known);
}

constexpr char kSlsqp[] = "--set solver.backend=nlopt --set solver.algorithm=slsqp";
constexpr char kIpopt[] = "--set solver.backend=ipopt";

INSTANTIATE_TEST_SUITE_P(
    Runs, GradientSolverOnGaitProblem,
    ::testing::Values(GaitProblemRun{"gait_tilt_rate", "Slsqp", kSlsqp, 0.0284653},
                      GaitProblemRun{"gait_tilt_rate", "Ipopt", kIpopt, 0.0284653},
                      GaitProblemRun{"gait_shape", "Slsqp", kSlsqp, 0.0617676},
                      GaitProblemRun{"gait_shape", "Ipopt", kIpopt, 0.0617676}),
    [](const ::testing::TestParamInfo<GaitProblemRun>& info) {
      return std::string(info.param.problem) + "_" + info.param.solver;
    });

// Ipopt on the robust circle (circle_continuous_gains.yaml, its acceptable-level keys as
// shipped; the held-out run off). It never meets its tol there: its sampled plant 4 fails
// next to ok points 4e-6 relative away, and after a stationary stretch of a few iterations
// it walks along the damping bound into them (problems/README.md). The file's acceptable
// keys end the stretch: converged_acceptable (measured 2026-12-25: Solved_To_Acceptable_Level
// after 86 evaluations, 29.4027 -> 16.5345) within the 400-evaluation budget, feasible, and
// at least 30 % below the initial objective (Ipopt 43.8 %, SLSQP's robust result 37.4 %).
// With the file's former acceptable_iter 4 it ran to the budget (max_evaluations, a stretch
// of three iterations) and this test fails. Ipopt's path moves with the last digits of the
// gradients, so a change that moves them can fail it too: the README's table then needs
// re-measuring (scripts/shipped_problems.sh).
TEST(OptimizeCommand, IpoptEndsAtTheAcceptableLevelOnTheCircleProblem) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("optimize " + ShippedProblemArg("circle_continuous_gains") +
                  " --set solver.backend=ipopt --set verify.samples=0 --out out",
              tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  EXPECT_THAT(s["status"].get<std::string>(), ::testing::AnyOf("converged", "converged_acceptable"))
      << s["message"];
  EXPECT_TRUE(s["feasible"].get<bool>());
  EXPECT_LT(s["evaluations"].get<int>(), 400);
  EXPECT_LE(s["best_objective"].get<double>(), 0.7 * s["initial_objective"].get<double>());
}

// The shipped robust gain problems besides the default one, each as shipped (its own solver,
// budget and 200 held-out plants): it converges (exit 0) to a feasible point at least 20 %
// below the initial objective (measured: circle 37.4 %, all references 29.0 %), and the
// result ends ok on at least as many held-out plants as the initial point, and on at least
// 99 % of them. With the circle's attitude damping bound at 0.2 instead of 0.5 the result
// ends ok on 185 of 200 against the initial 200 (a lightly damped pair at 13 rad/s that the
// plants with 15-28 % less roll/pitch authority cannot hold), and this test fails.
class ShippedGainProblem : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedGainProblem, ConvergesAndIsAsRobustAsItsStart) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("optimize " + ShippedProblemArg(GetParam()) + " --out out", tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  ASSERT_TRUE(s.is_object());
  EXPECT_EQ(s["status"], "converged") << s["message"];
  EXPECT_TRUE(s["feasible"].get<bool>());
  EXPECT_LE(s["best_objective"].get<double>(), 0.8 * s["initial_objective"].get<double>());
  const Json& v = s["verification"];
  ASSERT_EQ(v["samples"], 200);
  const double initial_ok = v["initial"]["ok_fraction"].get<double>();
  const double best_ok = v["best"]["ok_fraction"].get<double>();
  EXPECT_GE(best_ok, initial_ok) << v.dump();
  EXPECT_GE(best_ok, 0.99) << v.dump();
  EXPECT_TRUE(v["warning"].is_null()) << v.dump();
}

INSTANTIATE_TEST_SUITE_P(Problems, ShippedGainProblem,
                         ::testing::Values("circle_continuous_gains", "all_references"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

// From the paper's printed attitude gains (which violate (38)), with the Routh constraint
// on, the result satisfies (35)-(40) (and (20)): `tiltopt check best.yaml` exits 0.
TEST(OptimizeCommand, FromThePrintedGainsTheResultSatisfiesRouthHurwitz) {
  TempDir tmp;
  const std::string problem =
      "config:\n"
      "  gait: {type: cat_trot_continuous, amplitude: 0.65, period: 2}\n"
      "  reference: {type: line}\n"
      "  sim: {duration: 20, settle_time: 10}\n"
      "parameters:\n"
      "  - {name: k1_rp, paths: [\"controller.attitude.k1[0]\", \"controller.attitude.k1[1]\"],"
      " lower: 0.5, upper: 300, initial: 1, log: true}\n"
      "  - {name: k2_rp, paths: [\"controller.attitude.k2[0]\", \"controller.attitude.k2[1]\"],"
      " lower: 1, upper: 20000, initial: 10, log: true}\n"
      "  - {name: k3_rp, paths: [\"controller.attitude.k3[0]\", \"controller.attitude.k3[1]\"],"
      " lower: 0.5, upper: 200000, initial: 50, log: true}\n"
      "  - {name: k1_yaw, path: \"controller.attitude.k1[2]\", lower: 0.5, upper: 300,"
      " initial: 1, log: true}\n"
      "  - {name: k2_yaw, path: \"controller.attitude.k2[2]\", lower: 0.5, upper: 20000,"
      " initial: 1, log: true}\n"
      "  - {name: k3_yaw, path: \"controller.attitude.k3[2]\", lower: 0.5, upper: 200000,"
      " initial: 1, log: true}\n"
      "objective: [{metric: ise}]\n"
      "constraints: {routh: {enabled: true, margin: 0.001}}\n"
      "solver: {backend: nlopt, algorithm: cobyla, max_evaluations: 120}\n";
  ASSERT_TRUE(WriteFile(tmp.Path("paper.yaml"), problem));
  // The start is unstable indeed.
  const CommandResult before = Tiltopt(
      std::string("check --set gait.type=cat_trot_continuous ") + tiltopt::testing::kPaperGains,
      tmp.path());
  ASSERT_EQ(before.exit_code, 1) << Describe(before);
  const CommandResult r = Tiltopt("optimize paper.yaml --out out", tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const CommandResult check = Tiltopt("check out/best.yaml", tmp.path());
  EXPECT_EQ(check.exit_code, 0) << Describe(check);
  EXPECT_THAT(check.out, HasSubstr("all conditions hold"));
}

// Multi-start over 1 or 2 threads: byte-identical history.csv and best.yaml. The default
// problem with 4 sampled plants and 40 held-out ones: threads share starts and samples as
// with 16, at a quarter of the cost (the suite also runs under ASan).
TEST(OptimizeCommand, JobsDoNotChangeTheResult) {
  TempDir tmp;
  // At the second start's first point the flight diverges: the health rows, and the
  // rotor-acceleration bound's row with them, lead SLSQP back (problems/README.md).
  const std::string args =
      "optimize --set solver.multistart=2 --set solver.max_evaluations=25 --set "
      "config.sim.duration=20 --set uncertainty.samples=4 --set verify.samples=40 ";
  const CommandResult one = Tiltopt(args + "--jobs 1 --out one", tmp.path());
  ASSERT_EQ(one.exit_code, 0) << Describe(one);
  const CommandResult two = Tiltopt(args + "--jobs 2 --out two", tmp.path());
  ASSERT_EQ(two.exit_code, 0) << Describe(two);
  const std::string history = ReadFile(tmp.Path("one/history.csv"));
  // A row per evaluation of both starts (each at most 25; SLSQP may converge sooner).
  const Json s = ReadJson(tmp.Path("one/summary.json"));
  EXPECT_EQ(s["starts"], 2);
  EXPECT_EQ(std::count(history.begin(), history.end(), '\n'), 1 + s["evaluations"].get<int>());
  EXPECT_GT(s["evaluations"].get<int>(), 25);                 // both starts ran
  EXPECT_GT(s["per_start"][1]["evaluations"].get<int>(), 1);  // the failed start went on
  EXPECT_EQ(history, ReadFile(tmp.Path("two/history.csv")));
  EXPECT_EQ(ReadFile(tmp.Path("one/best.yaml")), ReadFile(tmp.Path("two/best.yaml")));
  EXPECT_THAT(history,
              ::testing::StartsWith("evaluation,start,attitude_k1_rp,attitude_k2_rp,attitude_k3_rp,"
                                    "objective,"));
}

// Ctrl-C: the solver stops at the next evaluation, the best point so far is written, and
// the exit code is 130.
TEST(OptimizeCommand, SigintStopsCleanlyAndWritesTheBestPoint) {
  TempDir tmp;
  // ISRES runs to its evaluation limit (ftol_rel = xtol_rel = 0: no other stop): hours here.
  // The signal is sent once out/.tiltopt.lock exists (the command's handlers are installed
  // by then), so no clock is involved.
  const std::string command =
      ShellQuote(TILTOPT_BINARY) +
      " optimize --set solver.algorithm=isres --set solver.max_evaluations=1000000 "
      "--set solver.ftol_rel=0 --set solver.xtol_rel=0 --out out >log.out 2>log.err & pid=$!; "
      "while [ ! -e out/.tiltopt.lock ] && kill -0 $pid 2>/dev/null; do sleep 0.01; done; "
      "kill -INT $pid; wait $pid; echo $?";
  const CommandResult r = RunCommand(command, tmp.path());
  EXPECT_EQ(r.out, "130\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  EXPECT_TRUE(fs::exists(tmp.Path("out/best.yaml")));
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  ASSERT_TRUE(s.is_object());
  EXPECT_EQ(s["status"], "interrupted");
  EXPECT_GT(s["evaluations"].get<int>(), 0);
  EXPECT_LT(s["evaluations"].get<int>(), 1000000);
  EXPECT_THAT(ReadFile(tmp.Path("log.err")), HasSubstr("interrupted"));
  const CommandResult again = Tiltopt("simulate out/best.yaml --out again", tmp.path());
  EXPECT_EQ(again.exit_code, 0) << Describe(again);
}

TEST(GradientCheckCommand, DefaultProblemPasses) {
  TempDir tmp;
  const CommandResult r = Tiltopt("gradient-check", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("attitude_k1_rp"));
  EXPECT_THAT(r.out, HasSubstr("PASS"));
  EXPECT_THAT(r.out, ::testing::Not(HasSubstr("adaptive steps")));  // rk4: no note
  // A tolerance no finite-difference gradient meets: the check can fail.
  const CommandResult strict = Tiltopt("gradient-check --tolerance 1e-300", tmp.path());
  EXPECT_EQ(strict.exit_code, 1) << Describe(strict);
}

// With an adaptive integrator the command says why AD and differences may disagree (on the
// default problem under dop853 they do, by 2-3 % on the run-health rows, and it fails).
TEST(GradientCheckCommand, AdaptiveIntegratorGetsANote) {
  TempDir tmp;
  const CommandResult r = Tiltopt(
      "gradient-check --set config.sim.integrator=dop853 --set uncertainty.samples=0", tmp.path());
  EXPECT_NE(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("note: scenario 'line' (dop853) integrates with adaptive steps"))
      << r.out;
}

// Every shipped problem (each file in problems/, so a new one is covered without editing
// this list): `gradient-check` at its initial point passes, AD against central differences
// of the simulations, step h = 1e-6 relative (the problems' finite_difference_step). The
// tolerance 1e-4 relative is derived from that step: truncation of a central difference is
// O(h^2) = 1e-12 relative; the metrics of a 6000-30000-step run carry a relative rounding
// noise of at most ~1e-12, which a difference over 2h turns into ~1e-12 / 1e-6 = 1e-6
// relative times |f| / |p df/dp| (at most ~10 for these metrics and parameters): 1e-5, and
// 1e-4 leaves a factor 10. This includes gait_tilt_rate.yaml, whose period places the
// breakpoints the steps end at: a derivative that ignores their motion misses it by more
// than 1e-2 relative on sup_error (the check is then `FAIL`), and gait_shape.yaml, whose
// start (phase_34 = 0, s = 1) has breakpoints of different rotors, and ramp ends, coinciding:
// with the first of them as the grid's T instead of their mean the phase column is one-sided
// (0.099 relative, `FAIL`).
std::vector<std::string> ShippedProblems() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(fs::path(TILTOPT_SOURCE_DIR) / "problems")) {
    if (e.path().extension() == ".yaml") out.push_back(e.path().stem().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

class GradientCheckShippedProblem : public ::testing::TestWithParam<std::string> {};

TEST_P(GradientCheckShippedProblem, AdMatchesCentralDifferences) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("gradient-check " + ShippedProblemArg(GetParam()) + " --tolerance 1e-4", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("PASS")) << Describe(r);
}

INSTANTIATE_TEST_SUITE_P(Problems, GradientCheckShippedProblem,
                         ::testing::ValuesIn(ShippedProblems()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

}  // namespace
}  // namespace tiltopt
