#include "tiltopt/opt/problem.h"

#include <algorithm>
#include <cmath>

#include "tiltopt/core/batch.h"

namespace tiltopt::opt {

const char* TerminationStatusName(TerminationStatus s) {
  switch (s) {
    case TerminationStatus::kConverged:
      return "converged";
    case TerminationStatus::kAcceptable:
      return "converged_acceptable";
    case TerminationStatus::kMaxEvaluations:
      return "max_evaluations";
    case TerminationStatus::kMaxTime:
      return "max_time";
    case TerminationStatus::kInterrupted:
      return "interrupted";
    case TerminationStatus::kInfeasible:
      return "infeasible";
    case TerminationStatus::kFailure:
      return "failure";
  }
  return "unknown";
}

double ConstraintViolation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                           const Eigen::VectorXd& upper) {
  double v = 0.0;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    if (!std::isfinite(g[i])) return kInfinity;
    v = std::max({v, lower[i] - g[i], g[i] - upper[i]});
  }
  return v;
}

BestPointTracker::BestPointTracker(const Problem& problem, double constraint_tol)
    : lower_(problem.constraint_lower_bounds()),
      upper_(problem.constraint_upper_bounds()),
      tol_(constraint_tol) {}

void BestPointTracker::Offer(const Eigen::VectorXd& x, const Evaluation& e) {
  if (!std::isfinite(e.objective)) return;
  const double violation = e.ok ? ConstraintViolation(e.constraints, lower_, upper_) : kInfinity;
  const bool feasible = violation <= tol_;
  const bool best_feasible = has_point_ && best_violation_ <= tol_;
  bool better;
  if (!has_point_) {
    better = true;
  } else if (feasible != best_feasible) {
    better = feasible;
  } else if (feasible) {
    better = e.objective < best_objective_;
  } else {
    better = violation < best_violation_ ||
             (violation == best_violation_ && e.objective < best_objective_);
  }
  if (!better) return;
  has_point_ = true;
  best_x_ = x;
  best_g_ = e.constraints;
  best_objective_ = e.objective;
  best_violation_ = violation;
}

void BestPointTracker::FillSummary(SolverSummary* s) const {
  if (!has_point_) return;
  s->best_x = best_x_;
  s->best_constraints = best_g_;
  s->best_objective = best_objective_;
  s->best_violation = best_violation_;
  s->feasible = best_violation_ <= tol_;
}

void Transfer(Wire& w, Evaluation& e) {
  w(e.objective)(e.constraints)(e.objective_gradient)(e.constraint_jacobian)(e.ok)(e.status);
}

void Transfer(Wire& w, SolverSummary& s) {
  w(s.solver)(s.algorithm)(s.status)(s.message)(s.evaluations)(s.gradient_evaluations);
  w(s.iterations)(s.wall_time_s)(s.initial_objective)(s.best_objective)(s.best_x);
  w(s.best_constraints)(s.best_violation)(s.feasible);
}

}  // namespace tiltopt::opt
