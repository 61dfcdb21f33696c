// A solver-independent nonlinear program and the typed result of solving it.
//
//   minimize f(x)  subject to  x_lower <= x <= x_upper,  g_lower <= g(x) <= g_upper
//
// Problems define variables, bounds, objective and constraints once (as ifopt's variable,
// constraint and cost sets); thin adapters (src/solvers/) map them onto NLopt, Ipopt and
// Ceres. Nothing here includes a solver header. Eigen only.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace tiltopt {
class Wire;
}

namespace tiltopt::opt {

inline constexpr double kInfinity = std::numeric_limits<double>::infinity();

// What one evaluation returns. A problem never throws out of Evaluate(): a failed
// evaluation (a simulation that diverged, say) returns ok = false with finite penalty
// values (documented by the problem), so every solver can keep going.
struct Evaluation {
  double objective = 0.0;
  Eigen::VectorXd constraints;          // g(x), size num_constraints()
  Eigen::VectorXd objective_gradient;   // df/dx, filled only when requested
  Eigen::MatrixXd constraint_jacobian;  // dg/dx (rows: constraints), only when requested
  bool ok = true;                       // false: the penalty values above stand in
  std::string status;                   // problem-defined, e.g. "ok", "diverged", "singular"
};

class Problem {
 public:
  virtual ~Problem() = default;

  virtual int num_variables() const = 0;
  virtual int num_constraints() const = 0;
  virtual std::vector<std::string> variable_names() const = 0;
  virtual std::vector<std::string> constraint_names() const = 0;
  virtual Eigen::VectorXd lower_bounds() const = 0;             // may hold -kInfinity
  virtual Eigen::VectorXd upper_bounds() const = 0;             // may hold +kInfinity
  virtual Eigen::VectorXd constraint_lower_bounds() const = 0;  // g_lower
  virtual Eigen::VectorXd constraint_upper_bounds() const = 0;  // g_upper
  virtual Eigen::VectorXd initial_point() const = 0;

  // True when Evaluate() can fill the gradient and Jacobian (exactly or by differences).
  virtual bool has_gradients() const = 0;

  // Evaluates at x. With `gradients`, also fills objective_gradient and
  // constraint_jacobian. Must be safe to call from several threads at once (multi-start).
  virtual Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const = 0;

  // Least-squares form, for Ceres: f(x) = 1/2 |r(x)|^2 with bounds only (constraints are
  // ignored). num_residuals() == 0 means the problem has no such form.
  virtual int num_residuals() const { return 0; }
  // Fills r (size num_residuals()) and, when `jacobian` is set, dr/dx. False on failure.
  virtual bool EvaluateResiduals(const Eigen::VectorXd& /*x*/, Eigen::VectorXd* /*r*/,
                                 Eigen::MatrixXd* /*jacobian*/) const {
    return false;
  }
};

// Settings common to every back-end; each ignores what does not apply to it.
struct SolverOptions {
  std::string algorithm;         // back-end specific name, e.g. "cobyla", "slsqp" (NLopt)
  std::string local_algorithm;   // NLopt MLSL's local optimizer
  double ftol_rel = 1e-6;        // relative change of the objective
  double xtol_rel = 1e-6;        // relative change of x
  double constraint_tol = 1e-6;  // allowed violation of g_lower <= g <= g_upper
  int max_evaluations = 500;     // objective evaluations (0: no limit)
  double max_time_s = 0.0;       // wall time (0: no limit)
  uint64_t seed = 1;             // for stochastic algorithms
  int population = 0;            // NLopt CRS2/ISRES/MLSL population (0: the library default)
  // Ipopt only: its "acceptable" termination, with Ipopt's own defaults (the option
  // documentation, IpOptErrorConvCheck.cpp). Ipopt ends with Solved_To_Acceptable_Level
  // once acceptable_iter successive iterates each have all of: scaled overall optimality
  // error <= acceptable_tol, unscaled dual infeasibility <= acceptable_dual_inf_tol,
  // unscaled constraint violation <= acceptable_constr_viol_tol, and relative objective
  // change |f_k - f_k-1| / max(1, |f_k|) <= acceptable_obj_change_tol (0 iterates: off).
  double acceptable_tol = 1e-6;
  int acceptable_iter = 15;
  double acceptable_dual_inf_tol = 1e10;
  double acceptable_constr_viol_tol = 1e-2;
  double acceptable_obj_change_tol = 1e20;
  // Set to true (e.g. by a SIGINT handler) to stop at the next evaluation; the best point
  // found so far is still returned.
  const std::atomic<bool>* stop = nullptr;
};

// The numeric options of SolverOptions, each listed once: its key (solver.KEY in a problem
// file), the field, and the least value it may take, `strict` when the value must exceed it
// (Ipopt's tolerances are > 0). The problem loader's key list and range checks walk this one
// list (io/problem_io.cc). `f(name, &field, minimum, strict)`; fields are double (least
// value 0: "must not be negative", or with `strict` "must be positive"), int or uint64_t.
template <class F>
void VisitNumericSolverOptions(SolverOptions* o, F&& f) {
  f("ftol_rel", &o->ftol_rel, 0, false);
  f("xtol_rel", &o->xtol_rel, 0, false);
  f("constraint_tol", &o->constraint_tol, 0, false);
  f("max_evaluations", &o->max_evaluations, 0, false);
  f("max_time_s", &o->max_time_s, 0, false);
  f("seed", &o->seed, 0, false);
  f("population", &o->population, 0, false);
  f("acceptable_tol", &o->acceptable_tol, 0, true);
  f("acceptable_iter", &o->acceptable_iter, 0, false);
  f("acceptable_dual_inf_tol", &o->acceptable_dual_inf_tol, 0, true);
  f("acceptable_constr_viol_tol", &o->acceptable_constr_viol_tol, 0, true);
  f("acceptable_obj_change_tol", &o->acceptable_obj_change_tol, 0, false);
}

enum class TerminationStatus {
  kConverged,       // a tolerance was met
  kAcceptable,      // Ipopt: only its looser "acceptable" tolerances were met (counts as
                    // converged)
  kMaxEvaluations,  // evaluation limit reached
  kMaxTime,         // time limit reached
  kInterrupted,     // options.stop was raised
  kInfeasible,      // the solver ended without a feasible point
  kFailure,         // the solver failed (message says why)
};
const char* TerminationStatusName(TerminationStatus s);  // "converged", "max_evaluations", ...

// What a solve returns (as Ceres's Summary): never just a line on stderr.
struct SolverSummary {
  std::string solver;     // "nlopt", "ipopt", "ceres"
  std::string algorithm;  // as run
  TerminationStatus status = TerminationStatus::kFailure;
  std::string message;           // the back-end's own words
  int evaluations = 0;           // objective evaluations
  int gradient_evaluations = 0;  // evaluations that also computed gradients
  int iterations = 0;            // where the back-end reports them
  double wall_time_s = 0.0;
  double initial_objective = 0.0;
  double best_objective = kInfinity;
  Eigen::VectorXd best_x;            // the best feasible point seen (else least infeasible)
  Eigen::VectorXd best_constraints;  // g at best_x
  double best_violation = 0.0;       // max violation of the constraint bounds at best_x
  bool feasible = false;             // best_violation <= constraint_tol
};

// Called after every evaluation a solver makes (serialized per solve), e.g. for history and
// progress. `x` and `e` are the evaluated point and its result.
using EvaluationObserver = std::function<void(const Eigen::VectorXd& x, const Evaluation& e)>;

class Solver {
 public:
  virtual ~Solver() = default;
  virtual std::string name() const = 0;
  // The algorithm names this back-end accepts (for validation and help texts).
  virtual std::vector<std::string> algorithms() const = 0;
  // Solves from problem.initial_point() (or `x0` when given). Never throws.
  virtual SolverSummary Solve(const Problem& problem, const SolverOptions& options,
                              const EvaluationObserver& observer = nullptr,
                              const Eigen::VectorXd* x0 = nullptr) const = 0;
};

// Max violation of lower <= g <= upper (0 when satisfied).
double ConstraintViolation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                           const Eigen::VectorXd& upper);

// Keeps the best point of a solve: feasible points (violation <= tol) beat infeasible ones;
// among feasible points the lower objective wins, among infeasible ones the lower violation.
// Back-ends feed every evaluation through it so that an interrupted or failed solve still
// reports the best point found so far.
class BestPointTracker {
 public:
  BestPointTracker(const Problem& problem, double constraint_tol);
  void Offer(const Eigen::VectorXd& x, const Evaluation& e);
  bool has_point() const { return has_point_; }
  // Copies best_x, best_objective, best_constraints, best_violation, feasible.
  void FillSummary(SolverSummary* summary) const;

 private:
  Eigen::VectorXd lower_, upper_;
  double tol_;
  bool has_point_ = false;
  double best_objective_ = kInfinity, best_violation_ = kInfinity;
  Eigen::VectorXd best_x_, best_g_;
};

// Every field, for batch results crossing between processes (tiltopt/core/batch.h).
void Transfer(Wire& w, Evaluation& e);
void Transfer(Wire& w, SolverSummary& s);

}  // namespace tiltopt::opt
