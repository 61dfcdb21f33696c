// NLopt back-end: maps an opt::Problem onto nlopt::opt.
//
// Algorithm table (name -> NLopt algorithm; how nonlinear constraints g_lower <= g <= g_upper
// are handled). Every finite side of a constraint becomes one NLopt constraint c(x) <= 0
// (g - upper, lower - g), an equality (lower == upper) becomes c(x) = g - upper = 0, all
// with tolerance options.constraint_tol.
//
//   cobyla     LN_COBYLA    inequalities and equalities natively
//   bobyqa     LN_BOBYQA    none natively -> AUGLAG(bobyqa)
//   neldermead LN_NELDERMEAD none natively -> AUGLAG(neldermead)
//   sbplx      LN_SBPLX     none natively -> AUGLAG(sbplx)
//   slsqp      LD_SLSQP     inequalities and equalities natively (needs gradients)
//   mma        LD_MMA       inequalities natively; equalities -> AUGLAG_EQ(mma), which
//                           penalizes only the equalities and hands the inequalities to MMA
//                           (needs gradients)
//   direct     GN_DIRECT    none natively -> AUGLAG(direct)      (finite bounds required)
//   direct_l   GN_DIRECT_L  none natively -> AUGLAG(direct_l)    (finite bounds required)
//   crs2       GN_CRS2_LM   none natively -> AUGLAG(crs2)        (finite bounds, seeded)
//   isres      GN_ISRES     inequalities and equalities natively (finite bounds, seeded)
//   mlsl       G_MLSL_LDS   none natively -> AUGLAG(mlsl); local optimizer from
//                           options.local_algorithm (default slsqp with gradients, else
//                           cobyla)                              (finite bounds, seeded)
//
// summary.algorithm names what actually ran, e.g. "auglag+bobyqa", "mlsl+slsqp".
//
// NLopt calls the objective and each constraint callback separately at the same x; the
// Evaluator below caches the last Problem::Evaluate result keyed by x so that one point
// costs one evaluation, which is what summary.evaluations counts. A cached result without
// gradients does not serve a request with gradients: SLSQP's line search evaluates f alone
// and then asks again, with gradients, at the accepted point, which costs a second
// evaluation there (cheaper than computing gradients at every line-search point when the
// problem's gradients are differences).
//
// Exceptions never cross NLopt's C callbacks (its C++ wrapper catches as well, but only to
// re-throw a generic error from optimize()): our callbacks catch everything, remember the
// message and call force_stop(), as nlopt.hpp's own myfunc does.

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <nlopt.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/opt/problem.h"
#include "tiltopt/solvers/solvers.h"

namespace tiltopt::solvers {
namespace {

using opt::TerminationStatus;

// What NLopt sees instead of a non-finite objective or constraint value: large enough to
// be worse than anything real, finite so that no algorithm's arithmetic turns it into NaN.
constexpr double kBig = 1e30;

struct AlgorithmInfo {
  const char* name;
  nlopt::algorithm algorithm;
  bool gradient;    // LD_*: needs Problem::has_gradients()
  bool global;      // needs finite bounds; cannot serve as MLSL's local optimizer
  bool stochastic;  // draws from NLopt's random number generator
  bool inequality;  // nonlinear inequality constraints natively
  bool equality;    // nonlinear equality constraints natively
};

constexpr AlgorithmInfo kAlgorithms[] = {
    // name        algorithm            grad   global stoch  ineq   eq
    {"cobyla", nlopt::LN_COBYLA, false, false, false, true, true},
    {"bobyqa", nlopt::LN_BOBYQA, false, false, false, false, false},
    {"neldermead", nlopt::LN_NELDERMEAD, false, false, false, false, false},
    {"sbplx", nlopt::LN_SBPLX, false, false, false, false, false},
    {"direct", nlopt::GN_DIRECT, false, true, false, false, false},
    {"direct_l", nlopt::GN_DIRECT_L, false, true, false, false, false},
    {"crs2", nlopt::GN_CRS2_LM, false, true, true, false, false},
    {"isres", nlopt::GN_ISRES, false, true, true, true, true},
    // MLSL-LDS samples a Sobol sequence, which is deterministic; it is still treated as
    // stochastic (seeded, under the RNG lock): cheap, and it keeps a seed reproducible
    // should NLopt's MLSL draw random numbers (plain G_MLSL does).
    {"mlsl", nlopt::G_MLSL_LDS, false, true, true, false, false},
    {"slsqp", nlopt::LD_SLSQP, true, false, false, true, true},
    {"mma", nlopt::LD_MMA, true, false, false, true, false},
};

const AlgorithmInfo* FindAlgorithm(const std::string& name) {
  for (const AlgorithmInfo& a : kAlgorithms) {
    if (name == a.name) return &a;
  }
  return nullptr;
}

std::string JoinNames(bool local_only) {
  std::string out;
  for (const AlgorithmInfo& a : kAlgorithms) {
    if (local_only && a.global) continue;
    if (!out.empty()) out += ", ";
    out += a.name;
  }
  return out;
}

// NLopt's random number generator is process-global unless libnlopt was built with
// thread-local storage (Debian 12's libnlopt has a TLS segment, so there it is per thread;
// the API cannot tell us). srand(seed) + optimize() of a
// stochastic algorithm therefore run under this lock so that a seed reproduces its result
// even when multi-start threads solve concurrently. The price: stochastic NLopt solves are
// serialized across threads; deterministic algorithms never take the lock.
std::mutex& RngMutex() {
  static std::mutex mutex;
  return mutex;
}

// nlopt_optimize() seeds the RNG from the clock on first use unless srand() was called. In
// a build with a shared RNG, that time seeding from a deterministic solve in one thread could
// race with a seeded stochastic solve in another; seeding once up front sets NLopt's
// "seeded" flag so that it never happens.
void SeedRngOnce() {
  static std::once_flag once;
  std::call_once(once, [] {
    std::lock_guard<std::mutex> lock(RngMutex());
    nlopt::srand(1);
  });
}

std::string ResultName(nlopt::result r) {
  const char* s = nlopt_result_to_string(static_cast<nlopt_result>(r));
  return s ? s : "UNKNOWN_RESULT";
}

// One NLopt constraint c(x) = sign * (g[index] - bound), <= 0 or == 0.
struct Side {
  int index;
  double bound;
  double sign;
};

// Owns the evaluations of one solve: cache, counters, tracker, observer and stop handling.
class Evaluator {
 public:
  Evaluator(const opt::Problem& problem, const opt::SolverOptions& options,
            const opt::EvaluationObserver& observer, std::vector<Side> inequalities,
            std::vector<Side> equalities)
      : problem_(problem),
        options_(options),
        observer_(observer),
        tracker_(problem, options.constraint_tol),
        n_(problem.num_variables()),
        m_(problem.num_constraints()),
        inequalities_(std::move(inequalities)),
        equalities_(std::move(equalities)) {}

  // The optimizer to force_stop(); with AUGLAG or MLSL this is the outer one, and NLopt
  // forwards the stop to the subsidiary optimizer it is running.
  void set_opt(nlopt::opt* o) { opt_ = o; }

  // Returns the evaluation at x, from the cache when x is the last point evaluated and the
  // cached result has gradients if they are asked for; null when options.stop was raised
  // while it ran (its runs were cut short: neither offered nor observed, and NLopt is
  // stopped). Throws on a malformed Evaluation (and passes on whatever Problem::Evaluate or
  // the observer throw); callers catch.
  const opt::Evaluation* At(const double* x, bool gradients) {
    if (has_cache_ && (cache_has_gradients_ || !gradients) &&
        std::equal(x, x + n_, cache_x_.data())) {
      return &cache_;
    }
    has_cache_ = false;  // until the new evaluation is complete and valid
    Eigen::VectorXd xv = Eigen::Map<const Eigen::VectorXd>(x, n_);
    opt::Evaluation e = problem_.Evaluate(xv, gradients);
    ++evaluations_;
    if (gradients) ++gradient_evaluations_;
    if (ShouldStop()) return nullptr;
    Validate(e, gradients);
    bool finite = std::isfinite(e.objective) && e.constraints.allFinite();
    if (gradients) {
      finite = finite && e.objective_gradient.allFinite() && e.constraint_jacobian.allFinite();
    }
    if (!finite) ++nonfinite_evaluations_;
    tracker_.Offer(xv, e);
    cache_x_ = std::move(xv);
    cache_ = std::move(e);
    cache_has_gradients_ = gradients;
    has_cache_ = true;
    if (observer_) observer_(cache_x_, cache_);
    return &cache_;
  }

  static double Objective(unsigned n, const double* x, double* grad, void* data) {
    auto* self = static_cast<Evaluator*>(data);
    try {
      const opt::Evaluation* e = self->ShouldStop() ? nullptr : self->At(x, grad != nullptr);
      if (e != nullptr) {
        if (grad) {
          for (unsigned j = 0; j < n; ++j) grad[j] = FiniteOr(e->objective_gradient[j], 0.0);
        }
        return FiniteOr(e->objective, kBig);
      }
    } catch (const std::exception& ex) {
      self->Fail(ex.what());
    } catch (...) {
      self->Fail("unknown exception");
    }
    if (grad) std::fill(grad, grad + n, 0.0);
    return kBig;
  }

  static void Inequalities(unsigned m, double* result, unsigned n, const double* x, double* grad,
                           void* data) {
    auto* self = static_cast<Evaluator*>(data);
    self->Constraints(self->inequalities_, m, result, n, x, grad);
  }

  static void Equalities(unsigned m, double* result, unsigned n, const double* x, double* grad,
                         void* data) {
    auto* self = static_cast<Evaluator*>(data);
    self->Constraints(self->equalities_, m, result, n, x, grad);
  }

  // Marks the solve as failed (first message wins) and stops NLopt.
  void Fail(const std::string& message) {
    if (error_.empty()) error_ = message.empty() ? "unknown error" : message;
    Halt();
  }

  const opt::BestPointTracker& tracker() const { return tracker_; }
  int evaluations() const { return evaluations_; }
  int gradient_evaluations() const { return gradient_evaluations_; }
  int nonfinite_evaluations() const { return nonfinite_evaluations_; }
  bool interrupted() const { return interrupted_; }
  const std::string& error() const { return error_; }

 private:
  static double FiniteOr(double v, double fallback) { return std::isfinite(v) ? v : fallback; }

  void Validate(const opt::Evaluation& e, bool gradients) const {
    if (e.constraints.size() != m_) {
      throw std::runtime_error("Evaluate returned " + std::to_string(e.constraints.size()) +
                               " constraint values, expected " + std::to_string(m_));
    }
    if (gradients && (e.objective_gradient.size() != n_ || e.constraint_jacobian.rows() != m_ ||
                      (m_ > 0 && e.constraint_jacobian.cols() != n_))) {
      throw std::runtime_error("Evaluate returned a gradient/Jacobian of the wrong size");
    }
  }

  // True when the solve must end now: after a failure, or once options.stop is raised.
  bool ShouldStop() {
    if (halted_) return true;
    if (options_.stop && options_.stop->load()) {
      interrupted_ = true;
      Halt();
      return true;
    }
    return false;
  }

  void Halt() {
    halted_ = true;
    try {
      if (opt_) opt_->force_stop();
    } catch (...) {
      // force_stop() only throws on an uninitialized nlopt::opt; nothing more to do then.
    }
  }

  void Constraints(const std::vector<Side>& sides, unsigned m, double* result, unsigned n,
                   const double* x, double* grad) {
    try {
      const opt::Evaluation* evaluation = ShouldStop() ? nullptr : At(x, grad != nullptr);
      if (evaluation != nullptr) {
        const opt::Evaluation& e = *evaluation;
        for (unsigned i = 0; i < m; ++i) {
          const Side& s = sides[i];
          // A non-finite g is reported as a huge violation, which pushes every algorithm
          // away from the point without poisoning its arithmetic.
          const double c = s.sign * (e.constraints[s.index] - s.bound);
          result[i] = std::isfinite(c) ? c : kBig;
          if (grad) {
            for (unsigned j = 0; j < n; ++j) {
              grad[i * n + j] = FiniteOr(s.sign * e.constraint_jacobian(s.index, j), 0.0);
            }
          }
        }
        return;
      }
    } catch (const std::exception& ex) {
      Fail(ex.what());
    } catch (...) {
      Fail("unknown exception");
    }
    std::fill(result, result + m, kBig);
    if (grad) std::fill(grad, grad + static_cast<size_t>(m) * n, 0.0);
  }

  const opt::Problem& problem_;
  const opt::SolverOptions& options_;
  const opt::EvaluationObserver& observer_;
  opt::BestPointTracker tracker_;
  const Eigen::Index n_, m_;
  const std::vector<Side> inequalities_, equalities_;
  nlopt::opt* opt_ = nullptr;

  bool has_cache_ = false, cache_has_gradients_ = false;
  Eigen::VectorXd cache_x_;
  opt::Evaluation cache_;

  int evaluations_ = 0, gradient_evaluations_ = 0, nonfinite_evaluations_ = 0;
  bool halted_ = false, interrupted_ = false;
  std::string error_;
};

nlopt::opt MakeOpt(nlopt::algorithm a, int n, const opt::SolverOptions& options) {
  nlopt::opt o(a, static_cast<unsigned>(n));
  // Subsidiary optimizers (AUGLAG's, MLSL's) need their own tolerances: without them they
  // only stop when the outer evaluation or time budget runs out.
  o.set_ftol_rel(options.ftol_rel);
  o.set_xtol_rel(options.xtol_rel);
  return o;
}

// What runs: the chosen algorithm, MLSL's local one, and the augmented Lagrangian that
// penalizes the constraints the chosen one cannot handle (using it as the subsidiary).
struct Plan {
  const AlgorithmInfo* info = nullptr;
  const AlgorithmInfo* local = nullptr;  // MLSL's local optimizer
  bool gradient = false, stochastic = false;
  std::optional<nlopt::algorithm> wrapper;
  std::string wrapper_name;
  std::vector<Side> inequalities, equalities;  // each finite side one NLopt constraint
  Eigen::VectorXd lb, ub, x0;                  // x0 projected into [lb, ub]
};

// The algorithm and MLSL's local one; an error message when either is unknown or needs
// gradients the problem lacks.
std::string ChooseAlgorithms(const opt::Problem& problem, const opt::SolverOptions& options,
                             Plan* plan) {
  plan->info = FindAlgorithm(options.algorithm);
  if (!plan->info) {
    return "unknown NLopt algorithm '" + options.algorithm + "'; valid: " + JoinNames(false);
  }
  const AlgorithmInfo* info = plan->info;
  if (info->algorithm == nlopt::G_MLSL_LDS) {
    const std::string local_name = !options.local_algorithm.empty() ? options.local_algorithm
                                   : problem.has_gradients()        ? "slsqp"
                                                                    : "cobyla";
    plan->local = FindAlgorithm(local_name);
    if (!plan->local || plan->local->global) {
      return "unknown MLSL local algorithm '" + local_name + "'; valid: " + JoinNames(true);
    }
  }
  const AlgorithmInfo* local = plan->local;
  plan->gradient = info->gradient || (local && local->gradient);
  if (plan->gradient && !problem.has_gradients()) {
    return std::string("NLopt ") + (local && local->gradient ? local->name : info->name) +
           " needs gradients, but the problem does not provide them (has_gradients() is "
           "false); use a derivative-free algorithm such as cobyla or bobyqa";
  }
  plan->stochastic = info->stochastic || (local && local->stochastic);
  return "";
}

// Bounds and start point (projected into the bounds: NLopt rejects one outside them with
// INVALID_ARGS); an error message when they are inconsistent.
std::string CheckBoundsAndStart(const opt::Problem& problem, const Eigen::VectorXd* x0_in,
                                Plan* plan) {
  const int n = problem.num_variables();
  plan->lb = problem.lower_bounds();
  plan->ub = problem.upper_bounds();
  plan->x0 = x0_in ? *x0_in : problem.initial_point();
  const Eigen::VectorXd &lb = plan->lb, &ub = plan->ub;
  if (n <= 0 || lb.size() != n || ub.size() != n || plan->x0.size() != n ||
      problem.constraint_lower_bounds().size() != problem.num_constraints() ||
      problem.constraint_upper_bounds().size() != problem.num_constraints()) {
    return "inconsistent problem dimensions (variables, bounds, start point or constraint "
           "bounds)";
  }
  for (int j = 0; j < n; ++j) {
    if (std::isnan(lb[j]) || std::isnan(ub[j]) || lb[j] > ub[j]) {
      return "invalid bounds for variable " + std::to_string(j);
    }
    if (plan->info->global && (!std::isfinite(lb[j]) || !std::isfinite(ub[j]))) {
      return std::string("NLopt ") + plan->info->name +
             " is a global algorithm and needs finite bounds on every variable; variable " +
             std::to_string(j) + " is unbounded";
    }
    if (!std::isfinite(plan->x0[j])) return "start point is not finite";
  }
  plan->x0 = plan->x0.cwiseMax(lb).cwiseMin(ub);
  return "";
}

// Each finite side of a constraint one NLopt constraint, and the wrapper for those the
// algorithm cannot handle; an error message for invalid constraint bounds.
std::string SplitConstraints(const opt::Problem& problem, Plan* plan) {
  const Eigen::VectorXd gl = problem.constraint_lower_bounds();
  const Eigen::VectorXd gu = problem.constraint_upper_bounds();
  for (int i = 0; i < problem.num_constraints(); ++i) {
    if (std::isnan(gl[i]) || std::isnan(gu[i]) || gl[i] > gu[i]) {
      return "invalid bounds for constraint " + std::to_string(i);
    }
    if (gl[i] == gu[i]) {
      if (!std::isfinite(gu[i])) {
        return "constraint " + std::to_string(i) + " is fixed at an infinite value";
      }
      plan->equalities.push_back({i, gu[i], 1.0});
      continue;
    }
    if (std::isfinite(gu[i])) plan->inequalities.push_back({i, gu[i], 1.0});
    if (std::isfinite(gl[i])) plan->inequalities.push_back({i, gl[i], -1.0});
  }
  const AlgorithmInfo* info = plan->info;
  if ((!plan->equalities.empty() && !info->equality) ||
      (!plan->inequalities.empty() && !info->inequality)) {
    // AUGLAG_EQ keeps the inequalities for the subsidiary optimizer (MMA handles them);
    // AUGLAG penalizes everything.
    const bool eq_only = info->inequality;
    plan->wrapper = eq_only ? nlopt::AUGLAG_EQ : nlopt::AUGLAG;
    plan->wrapper_name = eq_only ? "auglag_eq" : "auglag";
  }
  return "";
}

// The summary's counts, best point and status; a best point outside the constraints turns
// a normal end into kInfeasible.
void Finish(const Evaluator& evaluator, const opt::SolverOptions& options, TerminationStatus status,
            std::string message, opt::SolverSummary* summary) {
  summary->evaluations = evaluator.evaluations();
  summary->gradient_evaluations = evaluator.gradient_evaluations();
  summary->iterations = evaluator.evaluations();
  evaluator.tracker().FillSummary(summary);
  if (!summary->feasible && status != TerminationStatus::kInterrupted &&
      status != TerminationStatus::kFailure) {
    status = TerminationStatus::kInfeasible;
    std::ostringstream os;
    os << "; best point infeasible (violation " << summary->best_violation << " > "
       << options.constraint_tol << ")";
    message += os.str();
  }
  if (evaluator.nonfinite_evaluations() > 0) {
    message += "; " + std::to_string(evaluator.nonfinite_evaluations()) +
               " evaluations returned non-finite values (NLopt saw 1e30 / 0 gradients)";
  }
  summary->status = status;
  summary->message = std::move(message);
}

// The outermost NLopt object (the wrapper or the algorithm itself), without callbacks yet.
// set_local_optimizer copies its argument, so the nested ones can be locals here.
nlopt::opt MakeMainOpt(const Plan& plan, const opt::SolverOptions& options) {
  const int n = static_cast<int>(plan.x0.size());
  nlopt::opt core = MakeOpt(plan.info->algorithm, n, options);
  if (options.population > 0 && plan.info->stochastic) {
    core.set_population(static_cast<unsigned>(options.population));
  }
  if (plan.local) core.set_local_optimizer(MakeOpt(plan.local->algorithm, n, options));
  if (!plan.wrapper) return core;
  nlopt::opt main = MakeOpt(*plan.wrapper, n, options);
  main.set_local_optimizer(core);
  return main;
}

// Bounds, budgets and the callbacks (their data: the evaluator) on `main`, in place: the
// C++ wrapper's callback data keeps a pointer to `main` itself, so it must not move from
// here until optimize() returns.
void SetUpMainOpt(const Plan& plan, const opt::SolverOptions& options, Evaluator* evaluator,
                  nlopt::opt* main) {
  const int n = static_cast<int>(plan.x0.size());
  main->set_lower_bounds(std::vector<double>(plan.lb.data(), plan.lb.data() + n));
  main->set_upper_bounds(std::vector<double>(plan.ub.data(), plan.ub.data() + n));
  if (options.max_evaluations > 0) main->set_maxeval(options.max_evaluations);
  if (options.max_time_s > 0) main->set_maxtime(options.max_time_s);
  main->set_min_objective(&Evaluator::Objective, evaluator);
  if (!plan.inequalities.empty()) {
    main->add_inequality_mconstraint(
        &Evaluator::Inequalities, evaluator,
        std::vector<double>(plan.inequalities.size(), options.constraint_tol));
  }
  if (!plan.equalities.empty()) {
    main->add_equality_mconstraint(
        &Evaluator::Equalities, evaluator,
        std::vector<double>(plan.equalities.size(), options.constraint_tol));
  }
  evaluator->set_opt(main);
}

// Runs `main` from x0 (seeding NLopt's generator for a stochastic algorithm, under the lock
// that keeps concurrent solves from sharing it); returns NLopt's result and, when
// optimize() threw, its message.
nlopt::result Optimize(nlopt::opt* main, const Plan& plan, const opt::SolverOptions& options,
                       std::string* detail) {
  std::vector<double> x(plan.x0.data(), plan.x0.data() + plan.x0.size());
  double f = 0.0;
  SeedRngOnce();
  std::unique_lock<std::mutex> lock(RngMutex(), std::defer_lock);
  if (plan.stochastic) {
    lock.lock();
    nlopt::srand(static_cast<unsigned long>(options.seed));
  }
  try {
    return main->optimize(x, f);
  } catch (const std::exception& e) {
    // nlopt::opt::optimize throws for every negative result (also roundoff-limited and
    // forced stop); the code is still recorded.
    *detail = e.what();
    return main->last_optimize_result();
  }
}

// NLopt's result as a status and message.
TerminationStatus StatusOf(nlopt::result result, const Evaluator& evaluator,
                           const std::string& detail, std::string* message) {
  *message = ResultName(result);
  switch (result) {
    case nlopt::SUCCESS:
    case nlopt::STOPVAL_REACHED:
    case nlopt::FTOL_REACHED:
    case nlopt::XTOL_REACHED:
      return TerminationStatus::kConverged;
    case nlopt::MAXEVAL_REACHED:
      return TerminationStatus::kMaxEvaluations;
    case nlopt::MAXTIME_REACHED:
      return TerminationStatus::kMaxTime;
    case nlopt::ROUNDOFF_LIMITED:
      // NLopt's own advice: the result is usually still useful, just not to the tolerance.
      *message += ": roundoff limited the progress; the result is usually still useful";
      return TerminationStatus::kConverged;
    case nlopt::FORCED_STOP:
      if (evaluator.interrupted()) {
        *message += ": stopped by request (options.stop)";
        return TerminationStatus::kInterrupted;
      }
      *message += ": " + (!evaluator.error().empty() ? evaluator.error() : detail);
      return TerminationStatus::kFailure;
    default:  // FAILURE, INVALID_ARGS, OUT_OF_MEMORY
      if (!detail.empty()) *message += ": " + detail;
      return TerminationStatus::kFailure;
  }
}

void SolveImpl(const opt::Problem& problem, const opt::SolverOptions& options,
               const opt::EvaluationObserver& observer, const Eigen::VectorXd* x0,
               opt::SolverSummary* summary) {
  Plan plan;
  std::string error = ChooseAlgorithms(problem, options, &plan);
  if (error.empty()) error = CheckBoundsAndStart(problem, x0, &plan);
  if (error.empty()) error = SplitConstraints(problem, &plan);
  if (!error.empty()) {
    summary->status = TerminationStatus::kFailure;
    summary->message = error;
    return;
  }
  summary->algorithm = (plan.wrapper ? plan.wrapper_name + "+" : "") + plan.info->name +
                       (plan.local ? std::string("+") + plan.local->name : "");

  // The start point is evaluated first (counted; it seeds the tracker and the cache, with
  // gradients when the algorithm will ask for them so that its first call is a cache hit).
  Evaluator evaluator(problem, options, observer, plan.inequalities, plan.equalities);
  try {
    const opt::Evaluation* first = evaluator.At(plan.x0.data(), plan.gradient);
    if (first == nullptr) {
      summary->initial_objective = std::numeric_limits<double>::quiet_NaN();  // not known
      Finish(evaluator, options, TerminationStatus::kInterrupted,
             "stopped by request (options.stop) during the start point's evaluation", summary);
      return;
    }
    summary->initial_objective = first->objective;
  } catch (const std::exception& e) {
    Finish(evaluator, options, TerminationStatus::kFailure,
           std::string("evaluation at the start point failed: ") + e.what(), summary);
    return;
  } catch (...) {
    Finish(evaluator, options, TerminationStatus::kFailure,
           "evaluation at the start point failed: unknown exception", summary);
    return;
  }
  nlopt::opt main = MakeMainOpt(plan, options);
  SetUpMainOpt(plan, options, &evaluator, &main);
  std::string detail, message;
  const nlopt::result result = Optimize(&main, plan, options, &detail);
  const TerminationStatus status = StatusOf(result, evaluator, detail, &message);
  Finish(evaluator, options, status, std::move(message), summary);
}

class NloptSolver : public opt::Solver {
 public:
  std::string name() const override { return "nlopt"; }

  std::vector<std::string> algorithms() const override {
    std::vector<std::string> names;
    for (const AlgorithmInfo& a : kAlgorithms) names.emplace_back(a.name);
    return names;
  }

  opt::SolverSummary Solve(const opt::Problem& problem, const opt::SolverOptions& options,
                           const opt::EvaluationObserver& observer,
                           const Eigen::VectorXd* x0) const override {
    const auto start = std::chrono::steady_clock::now();
    opt::SolverSummary summary;
    summary.solver = "nlopt";
    summary.algorithm = options.algorithm;
    try {
      SolveImpl(problem, options, observer, x0, &summary);
    } catch (const std::exception& e) {
      // Setup failures (bad_alloc, NLopt rejecting a setting) end up here: never throw.
      summary.status = TerminationStatus::kFailure;
      summary.message = std::string("nlopt setup failed: ") + e.what();
    } catch (...) {
      summary.status = TerminationStatus::kFailure;
      summary.message = "nlopt setup failed: unknown exception";
    }
    summary.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return summary;
  }
};

}  // namespace

std::unique_ptr<opt::Solver> MakeNloptSolver() { return std::make_unique<NloptSolver>(); }

}  // namespace tiltopt::solvers
