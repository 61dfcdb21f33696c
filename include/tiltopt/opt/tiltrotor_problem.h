// The gait and gain design problem of the tilt-rotor as an opt::Problem: free parameters are
// config dot paths, the objective a weighted sum of summary metrics over scenarios, the
// constraints the paper's invertibility condition (20), Routh-Hurwitz (35)-(40) and the run's
// own health. Gradients of everything that needs a simulation come from forward-mode
// automatic differentiation (ceres::Jet through the templated closed loop), the rest from
// central differences of closed forms.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/opt/problem.h"
#include "tiltopt/opt/uncertainty.h"

namespace tiltopt::opt {

// One free parameter. Its value is written to every path (so roll and pitch gains can be
// tied: {"controller.attitude.k1[0]", "controller.attitude.k1[1]"}).
struct ParameterSpec {
  std::string name;                // label in history.csv; defaults to paths[0]
  std::vector<std::string> paths;  // config dot paths; a whole 3-vector path sets all entries
  double lower = 0.0, upper = 0.0, initial = 0.0;  // in the parameter's own units
  bool log_scale = false;                          // the solver works on ln(value); needs lower > 0
};

// One flight the objective averages over: the base config with these overrides applied.
struct ScenarioSpec {
  std::string name;
  Config config;        // resolved (base config + the scenario's overrides)
  double weight = 1.0;  // of this scenario's terms in the objective
};

// A metric of RunSummary: sup_error, ise, iae, effort, final_error (3-D norm at t_end).
struct ObjectiveTerm {
  std::string metric;
  double weight = 1.0;
};

// Upper bound on a metric in one scenario (empty: every scenario).
struct MetricBound {
  std::string metric;
  std::string scenario;
  double upper = kInfinity;
};

struct ConstraintSpec {
  // (20): normalized determinant (4 at alpha = 0) over the tilt range the gait visits stays
  // above this margin, with no sign change.
  bool invertibility = true;
  double invertibility_margin = 0.1;
  // (35)-(40) on every axis: k1, k2, k3 > margin and k1 k2 - k3 > margin (absolute, in the
  // gains' units).
  bool routh = true;
  double routh_margin = 1e-3;
  // Run health, two smooth rows per scenario (see problems/README.md, "Run health"): the
  // decoupling margin along the trajectory above min_decoupling_margin, and every rotor's
  // |varpi_i| above the speed at which the run fails (0 today) by rotor_speed_margin
  // [rad/s], each a soft minimum (Kreisselmeier-Steinhauser, KS) over the step ends with
  // `smoothing` as its width in normalized units; a run that fails adds 1 + (1 - t_end /
  // duration) to the violation, and its last state enters the soft minimum, so the row
  // still has a derivative that points back. Over the sampled plants: KS again.
  bool run_ok = true;
  double min_decoupling_margin = 0.05;
  double rotor_speed_margin = 30.0;
  double smoothing = 2e-3;
  // Optional third run-health row: the largest |roll| and |pitch| along the trajectory
  // (a soft maximum with the same smoothing, in radians, the failed run's offset and last
  // state as above) at most max_attitude [rad], 0 < max_attitude < pi/2. It sees a growing
  // attitude swing before a run fails (problems/README.md, "The attitude swing").
  std::optional<double> max_attitude;
  static constexpr double kMaxAttitudeLimit = 1.5707963267948966;  // pi/2, exclusive
  // Closed-loop poles of every axis' (35)-(40) polynomial: largest real part at most
  // max_real_part [1/s] and damping ratio -Re p / |p| at least min_damping (optional).
  std::optional<double> max_real_part;
  std::optional<double> min_damping;
  // The axes the pole rows cover (names of kStabilityAxes); empty: all six. A bound the
  // fixed gains of an untuned axis violate would make the problem infeasible.
  std::vector<std::string> pole_axes;
  std::optional<double> max_rotor_speed;  // rad/s, largest |varpi_i| along the run
  // rad/s: the continuous gait tilts at 4 A / T; the instant gait's tilt rate is unbounded in
  // the model, so the constraint fails for it whenever set.
  std::optional<double> max_tilt_rate;
  std::vector<MetricBound> metric_bounds;
};

// How gradients are computed: "ad" (ceres::Jet through the simulation, with central
// differences only for the columns AD cannot see: the period, phases and switch fraction of
// a periodic gait with jumps or kinks, and the yaw reference; see BlindToJets in
// tiltrotor_problem.cc), or "finite_difference" (central differences throughout).
struct ProblemSpec {
  std::vector<ScenarioSpec> scenarios;
  std::vector<ParameterSpec> parameters;
  std::vector<ObjectiveTerm> objective;
  ConstraintSpec constraints;
  std::string gradient = "ad";
  double finite_difference_step = 1e-6;  // relative to max(1, |x|)
  // A scenario that does not end ok contributes this penalty, scaled by how early it
  // stopped: penalty * (2 - t_end / duration), to each of its objective terms.
  double failure_penalty = 1e3;
  // Plants every evaluation simulates besides the nominal one (samples = 0: the nominal
  // only). The objective term of each metric is uncertainty.aggregate over the nominal and
  // the sampled runs of a scenario; every simulation-based constraint must hold on each.
  UncertaintySpec uncertainty;
};

// Names of the metrics an objective term or bound may use.
std::vector<std::string> ProblemMetricNames();

// Checks a spec (paths known and differentiable, bounds ordered, initial inside, log scale
// positive, metrics known, at least one scenario and one parameter). Empty when valid; each
// message names the offending item.
std::vector<std::string> ValidateProblemSpec(const ProblemSpec& spec);

// The axes of the Routh conditions (35)-(40), in the order of their constraint rows and of
// the pole rows.
inline constexpr const char* kStabilityAxes[] = {"roll", "pitch", "yaw", "altitude", "x", "y"};

// Writes `value` to a config at a parameter path ("gait.period", "controller.attitude.k1"
// for all three entries, "controller.attitude.k1[0]"). False if the path is not a numeric
// parameter.
bool SetConfigParameter(Config* config, const std::string& path, double value);
// Reads the value at a parameter path (a whole vector path: its first entry). False if the
// path is not a numeric parameter.
bool ConfigParameter(const Config& config, const std::string& path, double* value);

class TiltrotorProblem : public Problem {
 public:
  explicit TiltrotorProblem(ProblemSpec spec);  // spec must be valid

  int num_variables() const override;
  int num_constraints() const override;
  std::vector<std::string> variable_names() const override;
  std::vector<std::string> constraint_names() const override;
  Eigen::VectorXd lower_bounds() const override;
  Eigen::VectorXd upper_bounds() const override;
  Eigen::VectorXd constraint_lower_bounds() const override;
  Eigen::VectorXd constraint_upper_bounds() const override;
  Eigen::VectorXd initial_point() const override;
  bool has_gradients() const override { return true; }
  Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override;

  // Least squares for Ceres: residuals are the planar tracking errors (e_X, e_Y) sampled
  // every `residual_interval` seconds over t >= settle_time in each scenario, scaled by
  // sqrt(weight * interval) so that 1/2 |r|^2 approximates 1/2 sum weight * ise.
  int num_residuals() const override;
  bool EvaluateResiduals(const Eigen::VectorXd& x, Eigen::VectorXd* r,
                         Eigen::MatrixXd* jacobian) const override;
  double residual_interval() const { return 0.05; }

  // Parameter values (own units) of a solver point x (undoing log scaling), and back.
  Eigen::VectorXd ParameterValues(const Eigen::VectorXd& x) const;
  Eigen::VectorXd SolverPoint(const Eigen::VectorXd& values) const;
  // The scenario configs with the parameters of x written in.
  std::vector<Config> ConfigsAt(const Eigen::VectorXd& x) const;
  // The summaries of every scenario at x (for reports; status interrupted once stop()).
  std::vector<RunSummary> SimulateAt(const Eigen::VectorXd& x) const;
  // Gradients by central differences of Evaluate() (for gradient-check).
  Evaluation EvaluateFiniteDifference(const Eigen::VectorXd& x) const;

  // One run of a scenario on one plant, as reports need it.
  struct SampleRun {
    std::string status;                 // ok, diverged, singular
    std::vector<double> metric_values;  // per ProblemMetricNames() (NaN unless ok)
  };
  // The runs of every scenario at x on the nominal plant (index 0) and the N sampled ones
  // (1..N): [scenario][sample].
  std::vector<std::vector<SampleRun>> SampleRunsAt(const Eigen::VectorXd& x) const;

  // Threads for the runs of one evaluation (scenarios x samples; 0: one per core). The
  // results do not depend on it.
  void set_jobs(int jobs) { jobs_ = jobs; }
  int jobs() const { return jobs_; }
  // Whether double runs of sampled plant.* keys under rk4 may go in lockstep batches
  // (RunSampledPlants, core/plant_batch.h; the default). The results are the same bit for bit
  // either way; false runs each sample by itself (tests and benchmarks compare the two).
  void set_batch_plants(bool batch) { batch_plants_ = batch; }
  bool batch_plants() const { return batch_plants_; }
  // Raised (a signal handler, as SolverOptions::stop): every run of an evaluation in progress
  // ends at its next step with status interrupted, so that a stop does not wait for a whole
  // evaluation. Such an evaluation's values are meaningless; the solver adapters drop it.
  void set_stop(const std::atomic<bool>* stop) { stop_ = stop; }
  const std::atomic<bool>* stop() const { return stop_; }
  // The sampled plants' values, [scenario][sample - 1][distribution].
  const std::vector<std::vector<std::vector<double>>>& sample_values() const {
    return sample_values_;
  }

  const ProblemSpec& spec() const { return spec_; }

 private:
  ProblemSpec spec_;
  std::vector<std::string> constraint_names_;
  std::vector<std::vector<std::vector<double>>> sample_values_;
  int jobs_ = 0;
  bool batch_plants_ = true;
  const std::atomic<bool>* stop_ = nullptr;
};

}  // namespace tiltopt::opt
