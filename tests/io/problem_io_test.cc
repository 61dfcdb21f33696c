// The problem YAML loader: schema, defaults, strictness (file, line, key and suggestion in
// every error), --set on problem keys, and the embedded default problem.
#include "tiltopt/io/problem_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "support/test_util.h"

namespace tiltopt::io {
namespace {

using ::testing::HasSubstr;
using tiltopt::testing::ReadFile;
using tiltopt::testing::TempDir;
using tiltopt::testing::WriteFile;

// The back-ends' algorithm names as the command builds them from the solvers (the io layer
// does not link the solvers; a wrong name here would only weaken the algorithm tests).
const SolverCatalog& Catalog() {
  static const SolverCatalog catalog = {{"nlopt",
                                         {"cobyla", "bobyqa", "neldermead", "sbplx", "direct",
                                          "direct_l", "crs2", "isres", "mlsl", "slsqp", "mma"}},
                                        {"ipopt", {"ipopt"}},
                                        {"ceres", {"levenberg_marquardt", "dogleg"}}};
  return catalog;
}

constexpr char kMinimal[] =
    "parameters:\n"                          // 1
    "  - path: controller.attitude.k1[0]\n"  // 2
    "    lower: 10\n"                        // 3
    "    upper: 200\n"                       // 4
    "objective:\n"                           // 5
    "  - {metric: ise}\n";                   // 6

bool Load(const std::string& yaml, OptimizationProblem* p, ConfigError* e,
          const std::vector<std::string>& overrides = {}, const std::string& dir = "") {
  return LoadProblemFromString(yaml, "p.yaml", dir, overrides, Catalog(), p, e);
}

ConfigError LoadError(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  OptimizationProblem p;
  ConfigError e;
  EXPECT_FALSE(Load(yaml, &p, &e, overrides)) << yaml;
  return e;
}

TEST(ProblemIo, HappyPath) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("configs/base.yaml"),
                        "gait: {type: cat_trot_continuous, period: 2}\nsim: {duration: 80}\n"));
  const std::string yaml =
      "base: configs/base.yaml\n"
      "config:\n"
      "  sim: {duration: 40, settle_time: 20}\n"
      "  controller: {decoupler: modified}\n"
      "scenarios:\n"
      "  - name: circle\n"
      "    weight: 2.5\n"
      "    set: {reference.type: circle, initial.position: [5, 0, 0]}\n"
      "  - name: line\n"
      "    set: {reference.type: line, \"controller.position.k1[1]\": 2}\n"
      "parameters:\n"
      "  - name: k3_rp\n"
      "    paths: [\"controller.attitude.k3[0]\", \"controller.attitude.k3[1]\"]\n"
      "    lower: 1000\n"
      "    upper: 20000\n"
      "    initial: 9000\n"
      "    log: true\n"
      "  - path: gait.period\n"
      "    lower: 0.5\n"
      "    upper: 4\n"
      "objective:\n"
      "  - {metric: ise, weight: 1}\n"
      "  - {metric: sup_error, weight: 0.5}\n"
      "constraints:\n"
      "  invertibility: {enabled: false, margin: 0.2}\n"
      "  routh: {margin: 0.01}\n"
      "  run_ok: {enabled: true, min_decoupling_margin: 0.1, max_attitude: 0.6}\n"
      "  max_rotor_speed: 800\n"
      "  max_tilt_rate: 2.0\n"
      "  metric_bounds: [{metric: sup_error, scenario: circle, upper: 0.5}]\n"
      "gradient: finite_difference\n"
      "solver:\n"
      "  backend: nlopt\n"
      "  algorithm: mlsl\n"
      "  local_algorithm: slsqp\n"
      "  ftol_rel: 1e-5\n"
      "  xtol_rel: 1e-4\n"
      "  constraint_tol: 1e-7\n"
      "  max_evaluations: 321\n"
      "  max_time_s: 12.5\n"
      "  seed: 7\n"
      "  population: 30\n"
      "  multistart: 3\n";
  ASSERT_TRUE(WriteFile(tmp.Path("p.yaml"), yaml));
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(LoadProblem(tmp.Path("p.yaml"), {}, Catalog(), &p, &e)) << e.ToString();
  EXPECT_EQ(p.source, tmp.Path("p.yaml"));
  ASSERT_EQ(p.spec.scenarios.size(), 2u);
  const opt::ScenarioSpec& circle = p.spec.scenarios[0];
  EXPECT_EQ(circle.name, "circle");
  EXPECT_EQ(circle.weight, 2.5);
  EXPECT_EQ(circle.config.gait.type, "cat_trot_continuous");  // from base
  EXPECT_EQ(circle.config.sim.duration, 40);                  // config block over base
  EXPECT_EQ(circle.config.sim.settle_time, 20);
  EXPECT_EQ(circle.config.reference.type, "circle");  // scenario set
  EXPECT_EQ(circle.config.initial.position, Eigen::Vector3d(5, 0, 0));
  const opt::ScenarioSpec& line = p.spec.scenarios[1];
  EXPECT_EQ(line.weight, 1.0);
  EXPECT_EQ(line.config.reference.type, "line");
  EXPECT_EQ(line.config.controller.position.k1, Eigen::Vector2d(1, 2));
  EXPECT_EQ(line.config.initial.position, Eigen::Vector3d(0, 0, 0));

  ASSERT_EQ(p.spec.parameters.size(), 2u);
  const opt::ParameterSpec& k3 = p.spec.parameters[0];
  EXPECT_EQ(k3.name, "k3_rp");
  EXPECT_THAT(k3.paths,
              ::testing::ElementsAre("controller.attitude.k3[0]", "controller.attitude.k3[1]"));
  EXPECT_EQ(k3.lower, 1000);
  EXPECT_EQ(k3.upper, 20000);
  EXPECT_EQ(k3.initial, 9000);
  EXPECT_TRUE(k3.log_scale);
  const opt::ParameterSpec& period = p.spec.parameters[1];
  EXPECT_EQ(period.name, "gait.period");  // default: the first path
  EXPECT_EQ(period.initial, 2.0);         // default: the base config's value
  EXPECT_FALSE(period.log_scale);
  EXPECT_THAT(p.parameter_lines, ::testing::ElementsAre(12, 18));

  ASSERT_EQ(p.spec.objective.size(), 2u);
  EXPECT_EQ(p.spec.objective[1].metric, "sup_error");
  EXPECT_EQ(p.spec.objective[1].weight, 0.5);
  const opt::ConstraintSpec& c = p.spec.constraints;
  EXPECT_FALSE(c.invertibility);
  EXPECT_EQ(c.invertibility_margin, 0.2);
  EXPECT_TRUE(c.routh);
  EXPECT_EQ(c.routh_margin, 0.01);
  EXPECT_EQ(c.min_decoupling_margin, 0.1);
  EXPECT_EQ(c.max_attitude, 0.6);
  EXPECT_EQ(c.max_rotor_speed, 800);
  EXPECT_EQ(c.max_tilt_rate, 2.0);
  ASSERT_EQ(c.metric_bounds.size(), 1u);
  EXPECT_EQ(c.metric_bounds[0].scenario, "circle");
  EXPECT_EQ(c.metric_bounds[0].upper, 0.5);
  EXPECT_EQ(p.spec.gradient, "finite_difference");
  EXPECT_EQ(p.backend, "nlopt");
  EXPECT_EQ(p.solver.algorithm, "mlsl");
  EXPECT_EQ(p.solver.local_algorithm, "slsqp");
  EXPECT_EQ(p.solver.ftol_rel, 1e-5);
  EXPECT_EQ(p.solver.xtol_rel, 1e-4);
  EXPECT_EQ(p.solver.constraint_tol, 1e-7);
  EXPECT_EQ(p.solver.max_evaluations, 321);
  EXPECT_EQ(p.solver.max_time_s, 12.5);
  EXPECT_EQ(p.solver.seed, 7u);
  EXPECT_EQ(p.solver.population, 30);
  EXPECT_EQ(p.multistart, 3);
}

TEST(ProblemIo, Defaults) {
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(Load(kMinimal, &p, &e)) << e.ToString();
  ASSERT_EQ(p.spec.scenarios.size(), 1u);
  EXPECT_EQ(p.spec.scenarios[0].name, "base");
  EXPECT_EQ(p.spec.scenarios[0].weight, 1.0);
  EXPECT_EQ(ConfigToYaml(p.spec.scenarios[0].config), ConfigToYaml(Config{}));
  EXPECT_EQ(p.spec.parameters[0].initial, 60.0);  // the default config's k1[0]
  EXPECT_EQ(p.spec.parameters[0].name, "controller.attitude.k1[0]");
  EXPECT_EQ(p.spec.objective[0].weight, 1.0);
  const opt::ConstraintSpec c = p.spec.constraints;
  const opt::ConstraintSpec defaults;
  EXPECT_TRUE(c.invertibility && c.routh && c.run_ok);
  EXPECT_EQ(c.invertibility_margin, defaults.invertibility_margin);
  EXPECT_EQ(c.routh_margin, defaults.routh_margin);
  EXPECT_EQ(c.min_decoupling_margin, defaults.min_decoupling_margin);
  EXPECT_FALSE(c.max_rotor_speed.has_value());
  EXPECT_FALSE(c.max_tilt_rate.has_value());
  EXPECT_EQ(p.spec.gradient, "ad");
  EXPECT_EQ(p.backend, "nlopt");
  EXPECT_EQ(p.solver.algorithm, "cobyla");
  EXPECT_EQ(p.multistart, 1);
  EXPECT_EQ(p.base, "");
}

TEST(ProblemIo, TiedPathsAndWholeVectors) {
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(
      Load("parameters:\n"
           "  - paths:\n"
           "      - controller.attitude.k2[0]\n"
           "      - controller.attitude.k2[1]\n"
           "    lower: 100\n"
           "    upper: 5000\n"
           "  - {path: controller.position.k2, lower: 0.1, upper: 5}\n"
           "objective: [{metric: iae}]\n",
           &p, &e))
      << e.ToString();
  ASSERT_EQ(p.spec.parameters.size(), 2u);
  EXPECT_EQ(p.spec.parameters[0].paths.size(), 2u);
  EXPECT_EQ(p.spec.parameters[0].name, "controller.attitude.k2[0]");
  EXPECT_EQ(p.spec.parameters[0].initial, 1200.0);
  EXPECT_EQ(p.spec.parameters[1].initial, 1.0);  // first entry of the whole vector
}

TEST(ProblemIo, UnknownKeyNamesLineAndSuggests) {
  const ConfigError e = LoadError(
      "parameters:\n"
      "  - path: controller.attitude.k1[0]\n"
      "    lowr: 10\n"
      "    upper: 200\n"
      "objective: [{metric: ise}]\n");
  EXPECT_EQ(e.file, "p.yaml");
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "parameters[0].lowr");
  EXPECT_THAT(e.message, HasSubstr("did you mean 'parameters[0].lower'?"));

  const ConfigError top = LoadError(std::string(kMinimal) + "solvr: {algorithm: cobyla}\n");
  EXPECT_EQ(top.line, 7);
  EXPECT_THAT(top.message, HasSubstr("did you mean 'solver'?"));

  const ConfigError nested =
      LoadError(std::string(kMinimal) + "constraints:\n  routh: {margn: 1}\n");
  EXPECT_EQ(nested.line, 8);
  EXPECT_THAT(nested.message, HasSubstr("did you mean 'constraints.routh.margin'?"));
}

// The attitude bound lies in (0, pi/2): a swing past pi/2 is beyond any run's attitude limit.
TEST(ProblemIo, AttitudeBoundOutsideItsRangeNamesLineAndKey) {
  const ConfigError e =
      LoadError(std::string(kMinimal) + "constraints:\n  run_ok: {max_attitude: 1.6}\n");
  EXPECT_EQ(e.line, 8);
  EXPECT_EQ(e.key, "constraints.run_ok.max_attitude");
  EXPECT_THAT(e.message, HasSubstr("0 < value < pi/2"));
}

TEST(ProblemIo, UnknownParameterPath) {
  const ConfigError e = LoadError(
      "parameters:\n"
      "  - path: controller.attitude.k4[0]\n"
      "    lower: 10\n"
      "    upper: 200\n"
      "objective: [{metric: ise}]\n");
  EXPECT_EQ(e.file, "p.yaml");
  EXPECT_EQ(e.line, 2);
  EXPECT_EQ(e.key, "parameters[0].path");
  EXPECT_THAT(e.message, HasSubstr("unknown parameter path 'controller.attitude.k4[0]'"));
  EXPECT_THAT(e.message, HasSubstr("did you mean 'controller.attitude.k1[0]'?"));
  // A non-numeric key is not a parameter either.
  EXPECT_THAT(LoadError("parameters: [{path: gait.type, lower: 0, upper: 1}]\n"
                        "objective: [{metric: ise}]\n")
                  .message,
              HasSubstr("unknown parameter path 'gait.type'"));
}

TEST(ProblemIo, EmptyBounds) {
  const ConfigError e = LoadError(
      "parameters:\n"
      "  - path: gait.period\n"
      "    lower: 2\n"
      "    upper: 2\n"
      "    initial: 2\n"
      "objective: [{metric: ise}]\n");
  EXPECT_EQ(e.line, 4);
  EXPECT_EQ(e.key, "parameters[0].upper");
  EXPECT_THAT(e.message, HasSubstr("empty bounds"));
}

TEST(ProblemIo, InitialOutsideBounds) {
  const ConfigError e = LoadError(
      "parameters:\n"
      "  - path: gait.period\n"
      "    lower: 0.5\n"
      "    upper: 4\n"
      "    initial: 5\n"
      "objective: [{metric: ise}]\n");
  EXPECT_EQ(e.line, 5);
  EXPECT_EQ(e.key, "parameters[0].initial");
  EXPECT_THAT(e.message, HasSubstr("initial value 5 outside the bounds [0.5, 4]"));
  // The default initial value (the config's 60) outside the bounds: asks for `initial`.
  const ConfigError d = LoadError(
      "parameters: [{path: \"controller.attitude.k1[0]\", lower: 100, upper: 200}]\n"
      "objective: [{metric: ise}]\n");
  EXPECT_THAT(d.message, HasSubstr("give 'initial'"));
}

TEST(ProblemIo, LogScaleNeedsPositiveLowerBound) {
  const ConfigError e = LoadError(
      "parameters: [{path: controller.yaw_reference, lower: -1, upper: 1, log: true}]\n"
      "objective: [{metric: ise}]\n");
  EXPECT_EQ(e.key, "parameters[0].lower");
  EXPECT_THAT(e.message, HasSubstr("log scaling needs a positive lower bound"));
}

// constraints.poles.axes: a list of distinct axis names, each checked at its own line.
TEST(ProblemIo, PoleAxesAreCheckedAtTheirLines) {
  const std::string poles = std::string(kMinimal) +
                            "constraints:\n"          // 7
                            "  poles:\n"              // 8
                            "    min_damping: 0.5\n"  // 9
                            "    axes:\n";            // 10
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(Load(poles + "      - roll\n      - pitch\n", &p, &e)) << e.ToString();
  EXPECT_EQ(p.spec.constraints.pole_axes, (std::vector<std::string>{"roll", "pitch"}));

  const ConfigError unknown = LoadError(poles + "      - roll\n      - z\n");
  EXPECT_EQ(unknown.line, 12);
  EXPECT_EQ(unknown.key, "constraints.poles.axes");
  EXPECT_THAT(unknown.message, HasSubstr("expected one of roll, pitch, yaw, altitude, x, y"));
  const ConfigError twice = LoadError(poles + "      - x\n      - x\n");
  EXPECT_EQ(twice.line, 12);
  EXPECT_THAT(twice.message, HasSubstr("axis 'x' is listed twice"));
  const ConfigError scalar =
      LoadError(std::string(kMinimal) + "constraints: {poles: {min_damping: 0.5, axes: roll}}\n");
  EXPECT_EQ(scalar.line, 7);
  EXPECT_THAT(scalar.message, HasSubstr("expected a non-empty list of axes"));
}

// soft_sup_error is smooth in the parameters on rk4's fixed grid only; with the default
// dopri5 the problem is refused at the objective's line.
TEST(ProblemIo, SoftSupErrorNeedsTheFixedStepIntegrator) {
  const std::string params = "parameters: [{path: gait.period, lower: 0.5, upper: 4}]\n";
  const ConfigError e = LoadError(params + "objective: [{metric: soft_sup_error}]\n");
  EXPECT_EQ(e.key, "objective");
  EXPECT_EQ(e.line, 2);
  EXPECT_THAT(e.message, HasSubstr("soft_sup_error needs sim.integrator: rk4"));
  OptimizationProblem p;
  ConfigError none;
  EXPECT_TRUE(
      Load(params + "config: {sim: {integrator: rk4}}\nobjective: [{metric: soft_sup_error}]\n", &p,
           &none))
      << none.ToString();
}

TEST(ProblemIo, UnknownMetricAlgorithmBackend) {
  const std::string params = "parameters: [{path: gait.period, lower: 0.5, upper: 4}]\n";
  const ConfigError metric = LoadError(params + "objective: [{metric: ise2}]\n");
  EXPECT_EQ(metric.key, "objective[0].metric");
  EXPECT_THAT(metric.message, HasSubstr("unknown metric 'ise2'"));
  EXPECT_THAT(metric.message, HasSubstr("did you mean 'ise'?"));

  const ConfigError algorithm = LoadError(std::string(kMinimal) + "solver:\n  algorithm: cobila\n");
  EXPECT_EQ(algorithm.file, "p.yaml");
  EXPECT_EQ(algorithm.line, 8);
  EXPECT_EQ(algorithm.key, "solver.algorithm");
  EXPECT_THAT(algorithm.message, HasSubstr("unknown nlopt algorithm 'cobila'"));
  EXPECT_THAT(algorithm.message, HasSubstr("did you mean 'cobyla'?"));

  // An algorithm of another back-end is unknown to this one.
  EXPECT_THAT(
      LoadError(std::string(kMinimal) + "solver: {backend: ipopt, algorithm: cobyla}\n").message,
      HasSubstr("unknown ipopt algorithm 'cobyla'"));

  const ConfigError backend = LoadError(std::string(kMinimal) + "solver: {backend: nlop}\n");
  EXPECT_EQ(backend.key, "solver.backend");
  EXPECT_THAT(backend.message, HasSubstr("did you mean 'nlopt'?"));
  EXPECT_THAT(LoadError(std::string(kMinimal) + "solver: {multistart: 0}\n").message,
              HasSubstr("must be at least 1"));
}

// Every value a solver may try makes a valid config: bounds (and the initial value) that
// allow an impossible mass are the file's error at that bound's line, not a best.yaml that
// tiltopt then rejects. A range inside the valid values loads.
TEST(ProblemIo, ParameterBoundsMustGiveValidConfigs) {
  const std::string head = "objective: [{metric: ise}]\nparameters:\n  - path: vehicle.mass\n";
  const ConfigError lower = LoadError(head + "    lower: -1\n    upper: 1\n    initial: 0.5\n");
  EXPECT_EQ(lower.key, "parameters[0].lower");
  EXPECT_EQ(lower.line, 4);
  EXPECT_THAT(lower.message, HasSubstr("at lower = -1"));
  EXPECT_THAT(lower.message, HasSubstr("'vehicle.mass'"));
  const ConfigError upper = LoadError(head + "    lower: 0.1\n    upper: .inf\n    initial: 0.5\n");
  EXPECT_EQ(upper.key, "parameters[0].upper");
  EXPECT_EQ(upper.line, 5);
  OptimizationProblem p;
  ConfigError e;
  EXPECT_TRUE(Load(head + "    lower: 0.1\n    upper: 1\n    initial: 0.5\n", &p, &e)) << e.message;
}

// Counts that set a run's time and memory are bounded at load time, with file, line and key
// (a multistart of 1e8 once grew to 22 GB before failing): one more than the largest count
// is refused, and the largest loads (for the held-out count, 1000: loading draws every
// held-out plant, seconds for a million).
TEST(ProblemIo, CountsAreBounded) {
  const struct {
    const char* yaml;  // appended to kMinimal; %d is the count
    const char* key;
    int most, loads;
  } counts[] = {
      {"solver: {multistart: %d}\n", "solver.multistart", OptimizationProblem::kMaxStarts,
       OptimizationProblem::kMaxStarts},
      {"uncertainty: {samples: %d}\n", "uncertainty.samples", opt::UncertaintySpec::kMaxSamples,
       opt::UncertaintySpec::kMaxSamples},
      {"verify: {samples: %d}\n", "verify.samples", opt::UncertaintySpec::kMaxVerifySamples, 1000}};
  for (const auto& c : counts) {
    const auto with = [&](int n) {
      std::string text = c.yaml;
      text.replace(text.find("%d"), 2, std::to_string(n));
      return std::string(kMinimal) + text;
    };
    OptimizationProblem p;
    ConfigError e;
    EXPECT_TRUE(Load(with(c.loads), &p, &e)) << c.key << ": " << e.message;
    const ConfigError error = LoadError(with(c.most + 1));
    EXPECT_EQ(error.key, c.key);
    EXPECT_EQ(error.line, 7) << c.key;
    EXPECT_THAT(error.message, HasSubstr("at most " + std::to_string(c.most))) << c.key;
  }
}

// Ipopt's acceptable-level options: read from the file, Ipopt's documented defaults
// (IpOptErrorConvCheck.cpp) when absent, and rejected with file, line and key outside
// Ipopt's documented ranges (tolerances > 0, the change tolerance and the count >= 0).
TEST(ProblemIo, IpoptAcceptableOptions) {
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(Load(std::string(kMinimal) + "solver:\n"
                                           "  acceptable_tol: 1e-3\n"
                                           "  acceptable_iter: 4\n"
                                           "  acceptable_dual_inf_tol: 0.5\n"
                                           "  acceptable_constr_viol_tol: 1e-5\n"
                                           "  acceptable_obj_change_tol: 0\n",
                   &p, &e))
      << e.message;
  EXPECT_EQ(p.solver.acceptable_tol, 1e-3);
  EXPECT_EQ(p.solver.acceptable_iter, 4);
  EXPECT_EQ(p.solver.acceptable_dual_inf_tol, 0.5);
  EXPECT_EQ(p.solver.acceptable_constr_viol_tol, 1e-5);
  EXPECT_EQ(p.solver.acceptable_obj_change_tol, 0.0);

  ASSERT_TRUE(Load(kMinimal, &p, &e)) << e.message;
  EXPECT_EQ(p.solver.acceptable_tol, 1e-6);
  EXPECT_EQ(p.solver.acceptable_iter, 15);
  EXPECT_EQ(p.solver.acceptable_dual_inf_tol, 1e10);
  EXPECT_EQ(p.solver.acceptable_constr_viol_tol, 1e-2);
  EXPECT_EQ(p.solver.acceptable_obj_change_tol, 1e20);

  const struct {
    const char* key;
    const char* value;
    const char* message;
  } bad[] = {{"acceptable_tol", "0", "must be positive"},
             {"acceptable_dual_inf_tol", "-1", "must be positive"},
             {"acceptable_constr_viol_tol", "0", "must be positive"},
             {"acceptable_obj_change_tol", "-1e-3", "must not be negative"},
             {"acceptable_iter", "-1", "must be at least 0"},
             {"acceptable_iter", "2.5", ""},
             {"acceptable_tol", "tight", ""}};
  for (const auto& b : bad) {
    const ConfigError error = LoadError(std::string(kMinimal) + "solver:\n  backend: ipopt\n  " +
                                        b.key + ": " + b.value + "\n");
    EXPECT_EQ(error.file, "p.yaml") << b.key << "=" << b.value;
    EXPECT_EQ(error.line, 9) << b.key << "=" << b.value;
    EXPECT_EQ(error.key, std::string("solver.") + b.key) << b.value;
    EXPECT_THAT(error.message, HasSubstr(b.message)) << b.key << "=" << b.value;
  }
  // The same through --set.
  EXPECT_EQ(LoadError(kMinimal, {"solver.acceptable_tol=-1"}).key, "solver.acceptable_tol");
}

TEST(ProblemIo, ConfigErrorsPointAtTheProblemFile) {
  const ConfigError e = LoadError(std::string(kMinimal) +
                                  "scenarios:\n"
                                  "  - name: a\n"
                                  "    set:\n"
                                  "      sim.durration: 5\n");
  EXPECT_EQ(e.file, "p.yaml");
  EXPECT_EQ(e.line, 10);
  EXPECT_THAT(e.message, HasSubstr("did you mean 'sim.duration'?"));
  EXPECT_THAT(e.message, HasSubstr("scenario 'a' set"));

  const ConfigError block = LoadError(std::string(kMinimal) + "config:\n  sim: {duration: -1}\n");
  EXPECT_EQ(block.file, "p.yaml");
  EXPECT_EQ(block.line, 8);
  EXPECT_EQ(block.key, "sim.duration");

  const ConfigError base = LoadError(std::string(kMinimal) + "base: no/such/config.yaml\n");
  EXPECT_EQ(base.key, "base");
  EXPECT_THAT(base.message, HasSubstr("not found"));
}

TEST(ProblemIo, SetOverridesProblemKeys) {
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(Load(std::string(kMinimal) + "solver: {algorithm: bobyqa, max_evaluations: 100}\n",
                   &p, &e,
                   {"solver.max_evaluations=20", "parameters[0].initial=70",
                    "config.sim.duration=70", "constraints.max_tilt_rate=1.5"}))
      << e.ToString();
  EXPECT_EQ(p.solver.max_evaluations, 20);
  EXPECT_EQ(p.solver.algorithm, "bobyqa");
  EXPECT_EQ(p.spec.parameters[0].initial, 70);
  EXPECT_EQ(p.spec.scenarios[0].config.sim.duration, 70);
  EXPECT_EQ(p.spec.constraints.max_tilt_rate, 1.5);

  // Switching back-ends drops the file's (NLopt) algorithm for the new back-end's default.
  ASSERT_TRUE(Load(std::string(kMinimal) + "solver: {algorithm: bobyqa}\n", &p, &e,
                   {"solver.backend=ipopt"}))
      << e.ToString();
  EXPECT_EQ(p.backend, "ipopt");
  EXPECT_EQ(p.solver.algorithm, "ipopt");

  // Errors in overridden values are reported as --set.
  const ConfigError bad = LoadError(kMinimal, {"parameters[0].initial=500"});
  EXPECT_EQ(bad.file, "--set");
  EXPECT_EQ(bad.key, "parameters[0].initial");
  EXPECT_THAT(bad.message, HasSubstr("outside the bounds"));
  EXPECT_THAT(LoadError(kMinimal, {"solver.algoritm=cobyla"}).message,
              HasSubstr("did you mean 'solver.algorithm'?"));
  EXPECT_THAT(LoadError(kMinimal, {"parameters[3].lower=1"}).message,
              HasSubstr("index 3 out of range"));
  EXPECT_THAT(LoadError(kMinimal, {"solver.seed"}).message, HasSubstr("expected KEY=VALUE"));
}

TEST(ProblemIo, EmbeddedDefaultEqualsProblemsDefaultYaml) {
  const std::string file = ReadFile(std::string(TILTOPT_SOURCE_DIR) + "/problems/default.yaml");
  ASSERT_FALSE(file.empty());
  EXPECT_EQ(std::string(DefaultProblemYaml()), file)
      << "problems/default.yaml and kDefaultProblem in src/io/problem_io.cc differ";
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(LoadProblem("", {}, Catalog(), &p, &e)) << e.ToString();
  EXPECT_EQ(p.source, kDefaultProblemSource);
}

TEST(ProblemIo, EveryShippedProblemLoads) {
  int count = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(std::string(TILTOPT_SOURCE_DIR) + "/problems")) {
    if (entry.path().extension() != ".yaml") continue;
    ++count;
    OptimizationProblem p;
    ConfigError e;
    EXPECT_TRUE(LoadProblem(entry.path().string(), {}, Catalog(), &p, &e)) << e.ToString();
  }
  EXPECT_GE(count, 4);
}

// Every shipped problem that tunes controller gains is a robust one (README, "Shipped
// problems, measured": the nominal-plant optima of the gains lost up to 157 of 200 held-out
// plants): it flies sampled plants whose every distribution moves `plant.*` only (the
// controller keeps its nominal model, the mismatch the held-out verification tests; a
// `vehicle.*` draw would be a matched model), held out on `plant.*` too, and it bounds the
// damping of every closed-loop pole by at least 0.2 (without it the optima are attitude loops
// damped 0.1-0.16 next to diverging plants). Exact checks on the loaded problems.
TEST(ProblemIo, ShippedGainProblemsAreRobustOnThePlant) {
  int gain_problems = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(std::string(TILTOPT_SOURCE_DIR) + "/problems")) {
    if (entry.path().extension() != ".yaml") continue;
    OptimizationProblem p;
    ConfigError e;
    ASSERT_TRUE(LoadProblem(entry.path().string(), {}, Catalog(), &p, &e)) << e.ToString();
    bool tunes_gains = false;
    for (const opt::ParameterSpec& parameter : p.spec.parameters) {
      for (const std::string& path : parameter.paths) {
        tunes_gains = tunes_gains || path.rfind("controller.", 0) == 0;
      }
    }
    if (!tunes_gains) continue;
    ++gain_problems;
    const std::string name = entry.path().filename().string();
    EXPECT_GE(p.spec.uncertainty.samples, 4) << name;
    EXPECT_FALSE(p.spec.uncertainty.distributions.empty()) << name;
    for (const opt::UncertaintySpec* u : {&p.spec.uncertainty, &p.verify}) {
      for (const opt::Distribution& d : u->distributions) {
        EXPECT_EQ(d.key.rfind("plant.", 0), 0u) << name << ": " << d.key;
      }
    }
    EXPECT_GE(p.verify.samples, 200) << name;
    ASSERT_TRUE(p.spec.constraints.min_damping.has_value()) << name;
    EXPECT_GE(*p.spec.constraints.min_damping, 0.2) << name;
  }
  EXPECT_EQ(gain_problems, 3);  // default, circle_continuous_gains, all_references
}

}  // namespace
}  // namespace tiltopt::io
