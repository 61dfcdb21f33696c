// Ceres back-end: nonlinear least squares min 1/2 |r(x)|^2 over the problem's residuals
// (Problem::num_residuals() / EvaluateResiduals()), with the variable bounds as Ceres
// parameter bounds. General constraints have no place in this form and are ignored (the
// summary says so and still reports g at the best point).
//
// Bounds. Ceres handles them by projecting each trust-region step onto the box, but it
// rates the step with the model decrease of the unprojected step. Once a variable sits at
// its bound with the gradient pushing outward, every step loses most of its predicted
// decrease to the projection, the trust region shrinks geometrically and the solve stalls
// away from the minimum (bounded Rosenbrock stops at y = 0.2525 instead of 0.25, reporting
// convergence). So the adapter runs Ceres in rounds of a small active-set method: a
// variable at a bound with an outward gradient is held there (ceres::SubsetManifold) and
// Ceres restarts on the others; after a converged round, held variables whose gradient
// points back inside are released. Problems whose bounds are not active take one round.
//
// Ceres and glog headers stay in this file: the rest of tiltopt only sees opt::Solver.

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/solvers/solvers.h"

namespace tiltopt::solvers {
namespace {

using opt::TerminationStatus;

constexpr char kLevenbergMarquardt[] = "levenberg_marquardt";
constexpr char kDogleg[] = "dogleg";

// Why our own code (not Ceres) ended a round; Ceres only sees the callback's return value,
// so the reason is kept here and mapped to a status afterwards.
enum class StopReason { kNone, kInterrupted, kMaxEvaluations, kError };

// One successful evaluation, kept so that Ceres asking again for the same point does not
// re-run the problem (with bounds, Ceres's projected line search evaluates its final point
// with gradient, then again as the step's candidate, then again for the Jacobian).
struct CachedEvaluation {
  Eigen::VectorXd x, r;
  Eigen::MatrixXd jacobian;
  bool has_jacobian = false;
};

// State shared by the cost function, the iteration callback and the rounds of one solve.
// Ceres runs with num_threads = 1, so everything is only ever touched from the thread in
// Solve(): no locking is needed, and the observer is serialized as opt::EvaluationObserver
// promises.
struct SolveState {
  SolveState(const opt::Problem& p, const opt::SolverOptions& o, const opt::EvaluationObserver& obs)
      : problem(p),
        options(o),
        observer(obs),
        tracker(p, o.constraint_tol),
        lower(p.lower_bounds()),
        upper(p.upper_bounds()),
        held(p.num_variables(), false) {}

  const opt::Problem& problem;
  const opt::SolverOptions& options;
  const opt::EvaluationObserver& observer;
  opt::BestPointTracker tracker;
  const Eigen::VectorXd lower, upper;

  int evaluations = 0;           // calls of EvaluateResiduals that returned
  int gradient_evaluations = 0;  // ... with the Jacobian
  bool have_first_objective = false;
  double first_objective = 0.0;
  StopReason stop = StopReason::kNone;
  std::string error;  // what threw (or misbehaved) inside an evaluation

  // The last Jacobian handed to Ceres, as the gradient J^T r at its point.
  bool have_gradient = false;
  Eigen::VectorXd gradient_x, gradient;

  std::vector<bool> held;  // variables held at their bound in the current round
  bool rehold = false;     // the callback ended the round to hold another variable

  std::array<CachedEvaluation, 4> cache;
  size_t cache_next = 0;

  bool StopRequested() const {
    return options.stop != nullptr && options.stop->load(std::memory_order_relaxed);
  }
  bool EvaluationsExhausted() const {
    return options.max_evaluations > 0 && evaluations >= options.max_evaluations;
  }
};

// The variables that sit at a bound with the gradient of 1/2 |r|^2 pointing out of the
// box, i.e. that a minimizer must hold there.
std::vector<bool> OutwardAtBounds(const SolveState& s, const Eigen::VectorXd& x,
                                  const Eigen::VectorXd& g) {
  std::vector<bool> out(x.size(), false);
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    out[i] = (x[i] >= s.upper[i] && g[i] < 0) || (x[i] <= s.lower[i] && g[i] > 0);
  }
  return out;
}

// Residual block over the single parameter block x (size n). Evaluate() forwards to
// Problem::EvaluateResiduals with exact Jacobians and never lets an exception reach Ceres
// (unwinding through its C++ frames is not something Ceres is written for).
class ResidualCost final : public ceres::CostFunction {
 public:
  ResidualCost(SolveState* state, int num_variables, int num_residuals)
      : state_(state), n_(num_variables), m_(num_residuals) {
    set_num_residuals(m_);
    mutable_parameter_block_sizes()->push_back(n_);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const bool want_jacobian = jacobians != nullptr && jacobians[0] != nullptr;
    const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(parameters[0], n_);
    // Cached points cost nothing, so they are served even after a stop: that lets Ceres
    // finish its iteration normally instead of failing it.
    for (const CachedEvaluation& c : state_->cache) {
      if (c.x.size() == n_ && c.x == x && (c.has_jacobian || !want_jacobian)) {
        Output(c.x, c.r, want_jacobian ? &c.jacobian : nullptr, residuals, jacobians);
        return true;
      }
    }
    // Refusing evaluations (Ceres then shrinks the step) keeps a possibly expensive
    // simulation from running for nothing until the callback ends the round.
    if (state_->stop != StopReason::kNone) return false;
    if (state_->StopRequested()) {
      state_->stop = StopReason::kInterrupted;
      return false;
    }
    if (state_->EvaluationsExhausted()) {
      state_->stop = StopReason::kMaxEvaluations;
      return false;
    }
    try {
      return EvaluateOrThrow(x, want_jacobian, residuals, jacobians);
    } catch (const std::exception& e) {
      state_->error = std::string("evaluation threw: ") + e.what();
    } catch (...) {
      state_->error = "evaluation threw a non-standard exception";
    }
    state_->stop = StopReason::kError;
    return false;
  }

 private:
  bool EvaluateOrThrow(const Eigen::VectorXd& x, bool want_jacobian, double* residuals,
                       double** jacobians) const {
    Eigen::VectorXd r;
    Eigen::MatrixXd jacobian;
    const bool ok = state_->problem.EvaluateResiduals(x, &r, want_jacobian ? &jacobian : nullptr);
    ++state_->evaluations;
    if (want_jacobian) ++state_->gradient_evaluations;
    // A stop raised while it ran cut its runs short: not a point to offer or record.
    if (state_->StopRequested()) {
      state_->stop = StopReason::kInterrupted;
      return false;
    }
    if (ok && r.size() != m_) {
      throw std::runtime_error("EvaluateResiduals returned " + std::to_string(r.size()) +
                               " residuals, num_residuals() is " + std::to_string(m_));
    }
    if (ok && want_jacobian && (jacobian.rows() != m_ || jacobian.cols() != n_)) {
      throw std::runtime_error("EvaluateResiduals returned a " + std::to_string(jacobian.rows()) +
                               "x" + std::to_string(jacobian.cols()) + " Jacobian, expected " +
                               std::to_string(m_) + "x" + std::to_string(n_));
    }

    opt::Evaluation e;
    // A failed evaluation has no meaningful residuals; an infinite objective keeps it out of
    // the tracker (which ignores non-finite objectives) while the observer still sees it.
    e.objective = ok ? 0.5 * r.squaredNorm() : opt::kInfinity;
    e.ok = ok && std::isfinite(e.objective) && (!want_jacobian || jacobian.allFinite());
    e.status = !ok ? "residual evaluation failed" : e.ok ? "ok" : "non-finite residuals";
    // The least-squares form has no constraint values; an empty vector makes the tracker
    // rank points by objective alone. g at the best point is computed once at the end.
    e.constraints.resize(0);
    if (e.ok && want_jacobian) e.objective_gradient = jacobian.transpose() * r;
    if (!state_->have_first_objective) {
      state_->have_first_objective = true;
      state_->first_objective = e.objective;
    }
    if (state_->observer) state_->observer(x, e);
    state_->tracker.Offer(x, e);
    if (!e.ok) return false;

    CachedEvaluation& c = state_->cache[state_->cache_next];
    state_->cache_next = (state_->cache_next + 1) % state_->cache.size();
    c.x = x;
    c.r = std::move(r);
    c.jacobian = std::move(jacobian);
    c.has_jacobian = want_jacobian;
    Output(c.x, c.r, want_jacobian ? &c.jacobian : nullptr, residuals, jacobians);
    return true;
  }

  void Output(const Eigen::VectorXd& x, const Eigen::VectorXd& r, const Eigen::MatrixXd* jacobian,
              double* residuals, double** jacobians) const {
    Eigen::Map<Eigen::VectorXd>(residuals, m_) = r;
    if (jacobian == nullptr) return;
    // Ceres wants each Jacobian block row-major; Eigen's default storage is column-major.
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        jacobians[0], m_, n_) = *jacobian;
    state_->have_gradient = true;
    state_->gradient_x = x;
    state_->gradient = jacobian->transpose() * r;
  }

  SolveState* state_;
  int n_, m_;
};

// Runs after every minimizer iteration (accepted or not): the only place where Ceres lets
// us end a round cleanly.
class RoundCallback final : public ceres::IterationCallback {
 public:
  RoundCallback(SolveState* state, const double* x, int n) : state_(state), x_(x), n_(n) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (state_->stop == StopReason::kNone && state_->StopRequested()) {
      state_->stop = StopReason::kInterrupted;
    }
    if (state_->stop == StopReason::kInterrupted || state_->stop == StopReason::kError) {
      return ceres::SOLVER_ABORT;
    }
    if (state_->stop == StopReason::kMaxEvaluations || state_->EvaluationsExhausted()) {
      state_->stop = StopReason::kMaxEvaluations;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    // With update_state_every_iteration, x_ is the current iterate; after a successful step
    // Ceres has just evaluated its Jacobian, so the recorded gradient belongs to it.
    if ((summary.iteration == 0 || summary.step_is_successful) && state_->have_gradient &&
        state_->gradient_x == Eigen::Map<const Eigen::VectorXd>(x_, n_)) {
      const std::vector<bool> outward =
          OutwardAtBounds(*state_, state_->gradient_x, state_->gradient);
      for (int i = 0; i < n_; ++i) {
        if (outward[i] && !state_->held[i]) {
          state_->rehold = true;
          return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
        }
      }
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  SolveState* state_;
  const double* x_;
  int n_;
};

void AppendMessage(std::string* message, const std::string& part) {
  if (part.empty()) return;
  if (!message->empty()) *message += "; ";
  *message += part;
}

TerminationStatus MapCeresStatus(const ceres::Solver::Summary& s,
                                 const opt::SolverOptions& options) {
  switch (s.termination_type) {
    case ceres::CONVERGENCE:
    case ceres::USER_SUCCESS:
      return TerminationStatus::kConverged;
    case ceres::NO_CONVERGENCE: {
      const bool out_of_time =
          options.max_time_s > 0 && (s.message.find("time") != std::string::npos ||
                                     s.total_time_in_seconds >= options.max_time_s);
      return out_of_time ? TerminationStatus::kMaxTime : TerminationStatus::kMaxEvaluations;
    }
    case ceres::USER_FAILURE:
    case ceres::FAILURE:
      return TerminationStatus::kFailure;
  }
  return TerminationStatus::kFailure;
}

class CeresSolver final : public opt::Solver {
 public:
  std::string name() const override { return "ceres"; }
  std::vector<std::string> algorithms() const override { return {kLevenbergMarquardt, kDogleg}; }

  opt::SolverSummary Solve(const opt::Problem& problem, const opt::SolverOptions& options,
                           const opt::EvaluationObserver& observer,
                           const Eigen::VectorXd* x0) const override {
    const auto start = std::chrono::steady_clock::now();
    opt::SolverSummary summary;
    summary.solver = name();
    summary.algorithm = options.algorithm.empty() ? kLevenbergMarquardt : options.algorithm;
    try {
      SolveImpl(problem, options, observer, x0, start, &summary);
    } catch (const std::exception& e) {
      // Only our own set-up code can get here (evaluations catch their exceptions), e.g.
      // bad_alloc or a problem whose bounds accessors throw.
      summary.status = TerminationStatus::kFailure;
      AppendMessage(&summary.message, std::string("ceres adapter: ") + e.what());
    } catch (...) {
      summary.status = TerminationStatus::kFailure;
      AppendMessage(&summary.message, "ceres adapter: non-standard exception");
    }
    summary.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return summary;
  }

 private:
  // How the rounds ended (see SolveImpl).
  struct RoundsOutcome {
    TerminationStatus status = TerminationStatus::kFailure;
    int rounds = 0;
    bool have_initial = false;  // Ceres reported the start point's cost
    std::string note, error;    // error: the set-up failed, nothing ran
    ceres::Solver::Summary last;
  };

  void SolveImpl(const opt::Problem& problem, const opt::SolverOptions& options,
                 const opt::EvaluationObserver& observer, const Eigen::VectorXd* x0,
                 std::chrono::steady_clock::time_point start, opt::SolverSummary* summary) const {
    summary->status = TerminationStatus::kFailure;
    ceres::Solver::Options ceres_options;
    summary->message = Configure(summary->algorithm, options, &ceres_options);
    if (!summary->message.empty()) return;
    SolveState state(problem, options, observer);
    Eigen::VectorXd x;
    bool projected = false;
    summary->message = StartPoint(problem, state, x0, &x, &projected);
    if (!summary->message.empty()) return;
    const int n = problem.num_variables(), m = problem.num_residuals();
    ResidualCost cost(&state, n, m);
    RoundCallback callback(&state, x.data(), n);
    ceres_options.callbacks.push_back(&callback);
    RoundsOutcome outcome = RunRounds(&ceres_options, start, &cost, &state, &x, summary);
    if (!outcome.error.empty()) {
      summary->message = outcome.error;
      return;
    }
    if (!outcome.have_initial && state.have_first_objective) {
      // Ceres failed before reporting a cost (e.g. the start point's Jacobian failed).
      summary->initial_objective = state.first_objective;
    }
    summary->status = FinalStatus(state.stop, outcome.status);
    summary->evaluations = state.evaluations;
    summary->gradient_evaluations = state.gradient_evaluations;
    FillBest(problem, options, state, summary);
    AppendNotes(problem, options, state, outcome, projected, summary);
  }

  // Ceres's options for the algorithm and our tolerances; an error message for an unknown
  // algorithm.
  std::string Configure(const std::string& algorithm, const opt::SolverOptions& options,
                        ceres::Solver::Options* ceres_options) const {
    if (algorithm == kLevenbergMarquardt) {
      ceres_options->trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    } else if (algorithm == kDogleg) {
      ceres_options->trust_region_strategy_type = ceres::DOGLEG;
    } else {
      std::string valid;
      for (const std::string& a : algorithms()) valid += (valid.empty() ? "" : ", ") + a;
      return "unknown ceres algorithm \"" + algorithm + "\"; valid: " + valid;
    }
    ceres_options->linear_solver_type = ceres::DENSE_QR;  // small dense problems
    ceres_options->function_tolerance = options.ftol_rel;
    ceres_options->parameter_tolerance = options.xtol_rel;
    ceres_options->gradient_tolerance = 1e-10;
    // One thread: the cost function and callback share unsynchronized state, and results
    // stay bit-identical between runs (and between concurrent solves and serial ones).
    ceres_options->num_threads = 1;
    ceres_options->minimizer_progress_to_stdout = false;
    ceres_options->logging_type = ceres::SILENT;
    ceres_options->update_state_every_iteration = true;  // the callback reads x
    return "";
  }

  // The start point, checked (here rather than by Ceres, which would also log through glog)
  // and projected onto the bounds: Ceres refuses a start outside them, and projecting it is
  // what every bounded back-end effectively does at its first step. An error message when
  // the problem or the point is unusable.
  static std::string StartPoint(const opt::Problem& problem, const SolveState& state,
                                const Eigen::VectorXd* x0, Eigen::VectorXd* x, bool* projected) {
    const int n = problem.num_variables();
    if (problem.num_residuals() <= 0) {
      return "problem has no least-squares form (num_residuals() == 0)";
    }
    if (n <= 0) return "problem has no variables";
    *x = x0 != nullptr ? *x0 : problem.initial_point();
    if (x->size() != n || state.lower.size() != n || state.upper.size() != n) {
      return "initial point or bounds do not have num_variables() = " + std::to_string(n) +
             " entries";
    }
    for (int i = 0; i < n; ++i) {
      if (!(state.lower[i] <= state.upper[i])) {
        return "lower bound > upper bound for variable " + std::to_string(i);
      }
      if (!std::isfinite((*x)[i])) {
        return "initial point is not finite at variable " + std::to_string(i);
      }
    }
    const Eigen::VectorXd clamped = x->cwiseMax(state.lower).cwiseMin(state.upper);
    *projected = clamped != *x;
    *x = clamped;
    return "";
  }

  // The active-set rounds: Ceres on the free variables, then the active set recomputed at
  // its result, until it no longer changes. Enough rounds for the set to grow to every
  // variable and shrink again a few times; a problem that keeps changing it beyond that
  // ends with what it has.
  static RoundsOutcome RunRounds(ceres::Solver::Options* ceres_options,
                                 std::chrono::steady_clock::time_point start, ResidualCost* cost,
                                 SolveState* state, Eigen::VectorXd* x,
                                 opt::SolverSummary* summary) {
    const opt::SolverOptions& options = state->options;
    const int n = static_cast<int>(x->size()), m = state->problem.num_residuals();
    const int max_rounds = 2 * n + 4;
    RoundsOutcome out;
    while (true) {
      ++out.rounds;
      state->rehold = false;
      if (!SetBudgets(options, start, state->evaluations, ceres_options)) {
        out.status = TerminationStatus::kMaxTime;
        break;
      }
      std::string invalid;
      if (!ceres_options->IsValid(&invalid)) {  // Ceres itself would LOG(ERROR) this
        out.error = "invalid ceres options: " + invalid;
        return out;
      }
      RunRound(*ceres_options, cost, state, x, &out.last);
      summary->iterations += out.last.num_successful_steps + out.last.num_unsuccessful_steps;
      if (out.rounds == 1 && out.last.initial_cost >= 0) {
        summary->initial_objective = out.last.initial_cost;
        out.have_initial = true;
      }
      if (state->stop != StopReason::kNone) break;  // mapped by FinalStatus
      out.status = MapCeresStatus(out.last, options);
      if (!state->rehold && out.last.termination_type != ceres::CONVERGENCE) break;

      // Converged (or stopped to hold a variable): recompute the active set at x.
      if (!(state->have_gradient && state->gradient_x == *x)) {
        std::vector<double> r(m), jacobian(static_cast<size_t>(m) * n);
        const double* parameters[] = {x->data()};
        double* jacobians[] = {jacobian.data()};
        if (!cost->Evaluate(parameters, r.data(), jacobians)) break;
      }
      const std::vector<bool> active = OutwardAtBounds(*state, *x, state->gradient);
      if (active == state->held) {
        out.status = TerminationStatus::kConverged;  // KKT for the bounds, to Ceres's tolerance
        break;
      }
      if (std::count(active.begin(), active.end(), true) == n) {
        // Every variable at a bound with the gradient pointing out: a vertex minimum.
        state->held = active;
        out.status = TerminationStatus::kConverged;
        break;
      }
      if (out.rounds >= max_rounds) {
        out.note = "active set still changing after " + std::to_string(out.rounds) + " rounds";
        if (state->rehold) out.status = TerminationStatus::kFailure;
        break;
      }
      state->held = active;
    }
    return out;
  }

  // The budgets left for a round; false when the time is up. Every iteration evaluates at
  // least once, so the iteration limit never binds before the evaluation limit the callback
  // enforces.
  static bool SetBudgets(const opt::SolverOptions& options,
                         std::chrono::steady_clock::time_point start, int evaluations,
                         ceres::Solver::Options* ceres_options) {
    ceres_options->max_num_iterations = options.max_evaluations > 0
                                            ? std::max(1, options.max_evaluations - evaluations)
                                            : std::numeric_limits<int>::max();
    if (options.max_time_s <= 0) return true;
    const double used =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (used >= options.max_time_s) return false;
    ceres_options->max_solver_time_in_seconds = options.max_time_s - used;
    return true;
  }

  // Our own reasons to stop (interrupt, budget, a failed evaluation) override Ceres's.
  static TerminationStatus FinalStatus(StopReason stop, TerminationStatus status) {
    switch (stop) {
      case StopReason::kNone:
        return status;
      case StopReason::kInterrupted:
        return TerminationStatus::kInterrupted;
      case StopReason::kMaxEvaluations:
        return TerminationStatus::kMaxEvaluations;
      case StopReason::kError:
        return TerminationStatus::kFailure;
    }
    return status;
  }

  // The best point. Every point Ceres accepts was evaluated and offered to the tracker, so
  // the tracker's best is at least as good as Ceres's final point. It is also the only
  // record after USER_FAILURE / FAILURE, where Ceres leaves the parameter block untouched.
  static void FillBest(const opt::Problem& problem, const opt::SolverOptions& options,
                       const SolveState& state, opt::SolverSummary* summary) {
    state.tracker.FillSummary(summary);
    if (problem.num_constraints() == 0 || summary->best_x.size() != problem.num_variables()) {
      return;
    }
    const opt::Evaluation g = problem.Evaluate(summary->best_x, false);
    summary->best_constraints = g.constraints;
    summary->best_violation =
        g.ok ? opt::ConstraintViolation(g.constraints, problem.constraint_lower_bounds(),
                                        problem.constraint_upper_bounds())
             : opt::kInfinity;
    summary->feasible = summary->best_violation <= options.constraint_tol;
  }

  // The message: our reasons, Ceres's own, the active-set rounds, projection and ignored
  // constraints.
  static void AppendNotes(const opt::Problem& problem, const opt::SolverOptions& options,
                          const SolveState& state, const RoundsOutcome& outcome, bool projected,
                          opt::SolverSummary* summary) {
    std::string* message = &summary->message;
    AppendMessage(message, state.error);
    if (state.stop == StopReason::kInterrupted) AppendMessage(message, "stop raised");
    if (state.stop == StopReason::kMaxEvaluations) {
      AppendMessage(message,
                    "evaluation limit (" + std::to_string(options.max_evaluations) + ") reached");
    }
    if (summary->status == TerminationStatus::kMaxTime && outcome.last.message.empty()) {
      AppendMessage(message, "time limit reached");
    }
    AppendMessage(message, outcome.last.message);
    AppendMessage(message, outcome.last.BriefReport());
    if (outcome.rounds > 1 || std::count(state.held.begin(), state.held.end(), true) > 0) {
      std::string held;
      const std::vector<std::string> names = problem.variable_names();
      for (int i = 0; i < problem.num_variables(); ++i) {
        if (!state.held[i]) continue;
        held += (held.empty() ? "" : ", ") +
                (i < static_cast<int>(names.size()) ? names[i] : std::to_string(i));
      }
      AppendMessage(message, std::to_string(outcome.rounds) + " active-set round(s), held at " +
                                 "bounds: " + (held.empty() ? "none" : held));
    }
    AppendMessage(message, outcome.note);
    if (projected) AppendMessage(message, "initial point projected onto the bounds");
    if (problem.num_constraints() > 0) {
      AppendMessage(message, std::to_string(problem.num_constraints()) +
                                 " constraint(s) ignored (least-squares form, bounds only)");
    }
  }

  // One Ceres solve from *x with the variables in state->held fixed at their values. A
  // fresh ceres::Problem per round (and per Solve) keeps concurrent solves independent.
  static void RunRound(const ceres::Solver::Options& options, ResidualCost* cost, SolveState* state,
                       Eigen::VectorXd* x, ceres::Solver::Summary* summary) {
    const int n = static_cast<int>(x->size());
    ceres::Problem::Options problem_options;
    // The cost function is ours (it outlives the rounds and carries the solve's state).
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem ceres_problem(problem_options);
    double* block = x->data();
    ceres_problem.AddResidualBlock(cost, nullptr, block);
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(state->lower[i])) {
        ceres_problem.SetParameterLowerBound(block, i, state->lower[i]);
      }
      if (std::isfinite(state->upper[i])) {
        ceres_problem.SetParameterUpperBound(block, i, state->upper[i]);
      }
    }
    std::vector<int> held;
    for (int i = 0; i < n; ++i) {
      if (state->held[i]) held.push_back(i);
    }
    if (!held.empty()) {
      ceres_problem.SetManifold(block, new ceres::SubsetManifold(n, held));  // Problem owns it
    }
    *summary = ceres::Solver::Summary();
    ceres::Solve(options, &ceres_problem, summary);
  }
};

}  // namespace

std::unique_ptr<opt::Solver> MakeCeresSolver() {
  // Some Ceres failure paths (e.g. "Residual and Jacobian evaluation failed", which a
  // simulation diverging at the start point triggers) LOG(ERROR) regardless of
  // logging_type = SILENT, and glog writes to stderr until the program initializes it. A
  // solver reports through SolverSummary, never on stderr, so unless the host set glog up
  // itself, its threshold is raised once, before any of our solves can run (call_once
  // orders this write before every later read).
  static std::once_flag quiet_glog;
  std::call_once(quiet_glog, [] {
    if (!google::IsGoogleLoggingInitialized()) FLAGS_minloglevel = google::GLOG_FATAL;
  });
  return std::make_unique<CeresSolver>();
}

}  // namespace tiltopt::solvers
