// The Ipopt back-end: an opt::Problem as an Ipopt::TNLP, solved with MUMPS and a
// limited-memory quasi-Newton Hessian.
//
// Behaviour worth knowing:
//  - Constraints are real constraints (g_lower <= g(x) <= g_upper); the Jacobian is passed
//    dense (the problems are small and Evaluation holds a dense matrix anyway).
//  - Every point is evaluated once, with gradients: Ipopt asks for f, grad f, g and dg/dx in
//    separate calls, so the last Evaluation is cached and reused while x is unchanged.
//    x is compared instead of trusting new_x: Ipopt's line search re-requests a rejected
//    trial point recomputed with one ulp of rounding difference (seen on Rosenbrock:
//    2.9580000296999991 then 2.9580000297), so points equal to within a few ulps count as
//    the same point (the problem's own rounding noise is larger than that).
//  - A failed evaluation (ok == false, e.g. a simulation that diverged) is an evaluation
//    error for Ipopt once an ok point has been seen: eval_f and eval_g return false, and the
//    line search cuts the step back toward the last iterate. Before that (a start where a
//    run fails) its finite penalty values are passed through, so Ipopt has a direction back
//    (the smooth run-health rows). Passing penalties through everywhere, as before, took
//    256 evaluations on the robust default problem (123 now), over half at failing points:
//    the penalties jump where a run starts to fail, and Ipopt assumes continuous functions.
//    Non-finite values also make the eval method return false; at the starting point Ipopt
//    then gives up (reported as kFailure).
//  - No exception ever crosses a TNLP callback (Ipopt is C++ but its state after an
//    unwinding callback is unspecified): each callback catches everything, records the
//    text, returns false, and every later callback returns false too, so Ipopt stops at the
//    next intermediate_callback at the latest. The summary is then kFailure with that text.
//  - Limits (options.stop, max_evaluations, max_time_s) are checked before every new
//    evaluation (the evaluation is refused, so none is spent past a limit) and in
//    intermediate_callback (returning false ends the solve with User_Requested_Stop, which
//    is mapped back to the limit that fired).
//  - Options: tol = ftol_rel, constr_viol_tol = constraint_tol, max_iter = max_evaluations
//    (a large cap when 0), bound_relax_factor = 0 (see Run()), the acceptable_* options
//    from SolverOptions (Ipopt's defaults unless set), no ipopt.opt is read. An end at the
//    acceptable level is kAcceptable ("converged_acceptable"), not kConverged.
//  - Time: the limit is our own wall clock. Ipopt 3.11's max_cpu_time is deliberately NOT
//    set: its CpuTime() is getrusage(RUSAGE_SELF) (checked in the Debian libipopt.so.1), i.e.
//    CPU time of the whole process, so under multi-start (several solves in threads) it
//    would fire after max_time_s / (number of busy threads) of wall time. A
//    Maximum_CpuTime_Exceeded status is still mapped to kMaxTime.
//  - Thread safety: Debian 12's sequential MUMPS 5.5 (libdmumps_seq, as linked by
//    libipopt 3.11.9) is NOT safe for concurrent use, even with one MUMPS instance per
//    IpoptApplication: two solves in two threads crash (segfault, MUMPS printing
//    "PB allocation in DMUMPS_LOAD_INIT"), because MUMPS keeps factorization state in
//    Fortran module (global) variables. So all Ipopt code runs under one process-wide mutex
//    (IpoptMutex()). The mutex is released while the problem is evaluated (and the
//    observer runs), which is where multi-start spends its time, so evaluations of
//    concurrent solves still run in parallel; only Ipopt's own linear algebra is serialized.
//    This relies on MUMPS being called only from inside Ipopt, never from our callbacks,
//    and on its global state not outliving one MUMPS call (as the tests found: interleaved
//    factorizations of different solves give bitwise serial results). Each Solve() still
//    has its own IpoptApplication, TNLP and MUMPS instance. Verified by
//    ConcurrentSolvesMatchSerial in tests/solvers/ipopt_test.cc (bitwise equal results).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/solvers/solvers.h"

// Ipopt's headers are not -Wextra clean (unused parameters in inline defaults).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#pragma GCC diagnostic pop

namespace tiltopt::solvers {
namespace {

using Ipopt::Index;
using Ipopt::Number;
using Clock = std::chrono::steady_clock;

constexpr char kAlgorithm[] = "ipopt";

// Ipopt treats bounds at or beyond nlp_lower_bound_inf / nlp_upper_bound_inf (default
// -/+1e19) as absent; infinite bounds are passed as twice that.
constexpr double kIpoptInfinity = 2e19;

// Held while Ipopt (and so MUMPS) code runs; see the thread-safety note at the top.
std::mutex& IpoptMutex() {
  static std::mutex mutex;
  return mutex;
}

// Releases a held lock for the lifetime of the object and takes it again on destruction,
// also when an exception leaves the scope (Ipopt must be re-entered with the lock held).
class ScopedUnlock {
 public:
  explicit ScopedUnlock(std::unique_lock<std::mutex>& lock) : lock_(lock) { lock_.unlock(); }
  ~ScopedUnlock() { lock_.lock(); }
  ScopedUnlock(const ScopedUnlock&) = delete;
  ScopedUnlock& operator=(const ScopedUnlock&) = delete;

 private:
  std::unique_lock<std::mutex>& lock_;
};

double ToIpoptBound(double b) {
  if (b == opt::kInfinity) return kIpoptInfinity;
  if (b == -opt::kInfinity) return -kIpoptInfinity;
  return b;
}

const char* ApplicationReturnStatusName(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded:
      return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level:
      return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected:
      return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates:
      return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop:
      return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found:
      return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded:
      return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed:
      return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation:
      return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded:
      return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
      return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition:
      return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option:
      return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected:
      return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception:
      return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown:
      return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory:
      return "Insufficient_Memory";
    case Ipopt::Internal_Error:
      return "Internal_Error";
  }
  return "unknown Ipopt status";
}

// The problem as Ipopt sees it, plus the bookkeeping of one solve.
class ProblemTnlp : public Ipopt::TNLP {
 public:
  ProblemTnlp(const opt::Problem& problem, const opt::SolverOptions& options,
              const opt::EvaluationObserver& observer, Eigen::VectorXd start,
              Clock::time_point start_time, std::unique_lock<std::mutex>& ipopt_lock)
      : problem_(problem),
        options_(options),
        observer_(observer),
        n_(problem.num_variables()),
        m_(problem.num_constraints()),
        lower_(problem.lower_bounds()),
        upper_(problem.upper_bounds()),
        g_lower_(problem.constraint_lower_bounds()),
        g_upper_(problem.constraint_upper_bounds()),
        start_(std::move(start)),
        start_time_(start_time),
        ipopt_lock_(ipopt_lock),
        tracker_(problem, options.constraint_tol) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = n_;
    m = m_;
    nnz_jac_g = n_ * m_;  // dense
    nnz_h_lag = 0;        // limited-memory Hessian: no structure
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    return Guard("get_bounds_info", [&] {
      for (Index j = 0; j < n; ++j) {
        x_l[j] = ToIpoptBound(lower_[j]);
        x_u[j] = ToIpoptBound(upper_[j]);
      }
      for (Index i = 0; i < m; ++i) {
        g_l[i] = ToIpoptBound(g_lower_[i]);
        g_u[i] = ToIpoptBound(g_upper_[i]);
      }
      return true;
    });
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* /*z_L*/,
                          Number* /*z_U*/, Index /*m*/, bool init_lambda,
                          Number* /*lambda*/) override {
    // Only a primal start is known; Ipopt asks for multipliers only with warm_start_init_point,
    // which is never set.
    if (init_z || init_lambda) return false;
    if (init_x) std::copy(start_.data(), start_.data() + n, x);
    return true;
  }

  bool eval_f(Index n, const Number* x, bool /*new_x*/, Number& obj_value) override {
    return Guard("eval_f", [&] {
      const opt::Evaluation* e = EvaluationAt(n, x);
      if (e == nullptr || !std::isfinite(e->objective) || Undefined(*e)) return false;
      obj_value = e->objective;
      return true;
    });
  }

  bool eval_grad_f(Index n, const Number* x, bool /*new_x*/, Number* grad_f) override {
    return Guard("eval_grad_f", [&] {
      const opt::Evaluation* e = EvaluationAt(n, x);
      if (e == nullptr || !e->objective_gradient.allFinite()) return false;
      std::copy(e->objective_gradient.data(), e->objective_gradient.data() + n, grad_f);
      return true;
    });
  }

  bool eval_g(Index n, const Number* x, bool /*new_x*/, Index m, Number* g) override {
    return Guard("eval_g", [&] {
      const opt::Evaluation* e = EvaluationAt(n, x);
      if (e == nullptr || !e->constraints.allFinite() || Undefined(*e)) return false;
      std::copy(e->constraints.data(), e->constraints.data() + m, g);
      return true;
    });
  }

  bool eval_jac_g(Index n, const Number* x, bool /*new_x*/, Index m, Index /*nele_jac*/,
                  Index* iRow, Index* jCol, Number* values) override {
    return Guard("eval_jac_g", [&] {
      if (values == nullptr) {
        // Structure call (x may be null): all entries, row-major.
        for (Index i = 0, k = 0; i < m; ++i) {
          for (Index j = 0; j < n; ++j, ++k) {
            iRow[k] = i;
            jCol[k] = j;
          }
        }
        return true;
      }
      const opt::Evaluation* e = EvaluationAt(n, x);
      if (e == nullptr || !e->constraint_jacobian.allFinite()) return false;
      for (Index i = 0, k = 0; i < m; ++i) {
        for (Index j = 0; j < n; ++j, ++k) values[k] = e->constraint_jacobian(i, j);
      }
      return true;
    });
  }

  void finalize_solution(Ipopt::SolverReturn /*status*/, Index /*n*/, const Number* /*x*/,
                         const Number* /*z_L*/, const Number* /*z_U*/, Index /*m*/,
                         const Number* /*g*/, const Number* /*lambda*/, Number /*obj_value*/,
                         const Ipopt::IpoptData* /*ip_data*/,
                         Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    // Nothing to do: Ipopt's final iterate has been evaluated and offered to the tracker
    // already, and the reported point is the tracker's best.
  }

  bool intermediate_callback(Ipopt::AlgorithmMode /*mode*/, Index iter, Number /*obj_value*/,
                             Number /*inf_pr*/, Number /*inf_du*/, Number /*mu*/, Number /*d_norm*/,
                             Number /*regularization_size*/, Number /*alpha_du*/,
                             Number /*alpha_pr*/, Index /*ls_trials*/,
                             const Ipopt::IpoptData* /*ip_data*/,
                             Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    return Guard("intermediate_callback", [&] {
      iterations_ = std::max(iterations_, static_cast<int>(iter));
      return !failed() && !stop_reason_ && !CheckLimits();
    });
  }

  bool failed() const { return !error_.empty(); }
  const std::string& error() const { return error_; }
  const std::optional<opt::TerminationStatus>& stop_reason() const { return stop_reason_; }
  int evaluations() const { return evaluations_; }
  int iterations() const { return iterations_; }
  double initial_objective() const { return initial_objective_; }
  const opt::BestPointTracker& tracker() const { return tracker_; }

 private:
  // Runs a callback body; an exception becomes a recorded failure and `false`.
  template <typename Body>
  bool Guard(const char* where, Body&& body) {
    try {
      return body();
    } catch (const std::exception& e) {
      Fail(std::string(where) + ": " + e.what());
    } catch (...) {
      Fail(std::string(where) + ": unknown exception");
    }
    return false;
  }
  void Fail(const std::string& what) {
    if (error_.empty()) error_ = what;  // the first failure is the cause
  }

  // Sets stop_reason_ when a limit has been reached; true then.
  bool CheckLimits() {
    if (options_.stop != nullptr && options_.stop->load()) {
      stop_reason_ = opt::TerminationStatus::kInterrupted;
    } else if (options_.max_evaluations > 0 && evaluations_ >= options_.max_evaluations) {
      stop_reason_ = opt::TerminationStatus::kMaxEvaluations;
    } else if (options_.max_time_s > 0 &&
               std::chrono::duration<double>(Clock::now() - start_time_).count() >=
                   options_.max_time_s) {
      stop_reason_ = opt::TerminationStatus::kMaxTime;
    }
    return stop_reason_.has_value();
  }

  // A failed evaluation after an ok one: an evaluation error for Ipopt (see the top of the
  // file).
  bool Undefined(const opt::Evaluation& e) const { return !e.ok && seen_ok_; }

  // Whether x is the cached point up to a few ulps of rounding (see the top of the file).
  bool SamePoint(Index n, const Number* x) const {
    constexpr double kUlps = 4 * std::numeric_limits<double>::epsilon();
    for (Index j = 0; j < n; ++j) {
      const double c = cached_x_[j];
      if (x[j] != c && !(std::abs(x[j] - c) <= kUlps * std::max(std::abs(x[j]), std::abs(c)))) {
        return false;
      }
    }
    return true;
  }

  // The evaluation (with gradients) at x, from the cache when x is the last point.
  // nullptr when no evaluation may be made (a limit was reached, or an earlier callback
  // failed): the caller returns false and Ipopt stops at its next intermediate_callback.
  const opt::Evaluation* EvaluationAt(Index n, const Number* x) {
    if (failed() || stop_reason_) return nullptr;
    if (have_cached_ && SamePoint(n, x)) return &cached_;
    if (CheckLimits()) return nullptr;
    have_cached_ = false;
    cached_x_ = Eigen::Map<const Eigen::VectorXd>(x, n);
    // Not Ipopt code: let concurrent solves use Ipopt meanwhile.
    ScopedUnlock unlocked(ipopt_lock_);
    ++evaluations_;  // counted before the call: a throwing Evaluate() was a call as well
    opt::Evaluation e = problem_.Evaluate(cached_x_, true);
    // A stop raised while it ran cut its runs short: not a point to offer or record.
    if (options_.stop != nullptr && options_.stop->load()) {
      stop_reason_ = opt::TerminationStatus::kInterrupted;
      return nullptr;
    }
    if (e.constraints.size() != m_ || e.objective_gradient.size() != n_ ||
        e.constraint_jacobian.rows() != m_ || e.constraint_jacobian.cols() != n_) {
      std::ostringstream msg;
      msg << "Evaluate() returned g of size " << e.constraints.size() << ", gradient of size "
          << e.objective_gradient.size() << " and a " << e.constraint_jacobian.rows() << "x"
          << e.constraint_jacobian.cols() << " Jacobian for " << n_ << " variables and " << m_
          << " constraints";
      throw std::runtime_error(msg.str());
    }
    if (evaluations_ == 1) initial_objective_ = e.objective;
    seen_ok_ = seen_ok_ || e.ok;
    tracker_.Offer(cached_x_, e);
    if (observer_) observer_(cached_x_, e);
    cached_ = std::move(e);
    have_cached_ = true;
    return &cached_;
  }

  const opt::Problem& problem_;
  const opt::SolverOptions& options_;
  const opt::EvaluationObserver& observer_;
  const int n_, m_;
  const Eigen::VectorXd lower_, upper_, g_lower_, g_upper_, start_;
  const Clock::time_point start_time_;
  std::unique_lock<std::mutex>& ipopt_lock_;  // held by Run() around all Ipopt calls
  opt::BestPointTracker tracker_;

  bool have_cached_ = false;
  bool seen_ok_ = false;  // an evaluation so far was ok (see Undefined())
  Eigen::VectorXd cached_x_;
  opt::Evaluation cached_;

  int evaluations_ = 0;
  int iterations_ = 0;
  double initial_objective_ = 0.0;
  std::string error_;
  std::optional<opt::TerminationStatus> stop_reason_;
};

std::string LimitMessage(opt::TerminationStatus s, const opt::SolverOptions& options) {
  std::ostringstream msg;
  switch (s) {
    case opt::TerminationStatus::kInterrupted:
      msg << "interrupted (options.stop raised)";
      break;
    case opt::TerminationStatus::kMaxEvaluations:
      msg << "evaluation limit reached (" << options.max_evaluations << ")";
      break;
    case opt::TerminationStatus::kMaxTime:
      msg << "time limit reached (" << options.max_time_s << " s)";
      break;
    default:
      msg << opt::TerminationStatusName(s);
  }
  return msg.str();
}

class IpoptSolver : public opt::Solver {
 public:
  std::string name() const override { return "ipopt"; }
  std::vector<std::string> algorithms() const override { return {kAlgorithm}; }

  opt::SolverSummary Solve(const opt::Problem& problem, const opt::SolverOptions& options,
                           const opt::EvaluationObserver& observer,
                           const Eigen::VectorXd* x0) const override {
    const Clock::time_point start_time = Clock::now();
    opt::SolverSummary summary;
    summary.solver = name();
    summary.algorithm = kAlgorithm;
    try {
      Run(problem, options, observer, x0, start_time, &summary);
    } catch (const std::exception& e) {
      summary.status = opt::TerminationStatus::kFailure;
      summary.message = std::string("ipopt: ") + e.what();
    } catch (...) {
      summary.status = opt::TerminationStatus::kFailure;
      summary.message = "ipopt: unknown exception";
    }
    summary.wall_time_s = std::chrono::duration<double>(Clock::now() - start_time).count();
    return summary;
  }

 private:
  // The algorithm, gradients and dimensions; the start point clipped into the bounds (Ipopt
  // pushes it strictly inside them itself, bound_push; clipping first makes a start outside
  // the box well defined). An error message when the problem cannot be solved here.
  static std::string CheckProblem(const opt::Problem& problem, const opt::SolverOptions& options,
                                  const Eigen::VectorXd* x0, Eigen::VectorXd* start) {
    if (!options.algorithm.empty() && options.algorithm != kAlgorithm) {
      return "unknown ipopt algorithm '" + options.algorithm +
             "'; valid: " + std::string(kAlgorithm);
    }
    if (!problem.has_gradients()) {
      return "ipopt needs gradients, but the problem provides none (has_gradients() is false)";
    }
    const int n = problem.num_variables(), m = problem.num_constraints();
    const Eigen::VectorXd lower = problem.lower_bounds(), upper = problem.upper_bounds();
    *start = x0 != nullptr ? *x0 : problem.initial_point();
    if (start->size() != n || lower.size() != n || upper.size() != n ||
        problem.constraint_lower_bounds().size() != m ||
        problem.constraint_upper_bounds().size() != m) {
      return "inconsistent problem dimensions (start point, bounds, constraints)";
    }
    *start = start->cwiseMax(lower).cwiseMin(upper);
    return "";
  }

  // Ipopt's iteration cap: each iteration evaluates at least once, so max_evaluations
  // iterations never cut a solve shorter than the evaluation limit does. "No limit" gets a
  // practically unlimited cap instead of Ipopt's default 3000.
  static int MaxIterations(const opt::SolverOptions& options) {
    return options.max_evaluations > 0 ? options.max_evaluations : 100000000;
  }

  // Our options on the application; an error message for a value Ipopt refuses.
  static std::string SetOptions(const opt::SolverOptions& options,
                                Ipopt::OptionsList* ipopt_options) {
    const bool ok = ipopt_options->SetIntegerValue("print_level", 0) &&
                    ipopt_options->SetStringValue("sb", "yes") &&
                    ipopt_options->SetStringValue("linear_solver", "mumps") &&
                    ipopt_options->SetStringValue("hessian_approximation", "limited-memory") &&
                    ipopt_options->SetNumericValue("tol", options.ftol_rel) &&
                    ipopt_options->SetNumericValue("constr_viol_tol", options.constraint_tol) &&
                    ipopt_options->SetIntegerValue("max_iter", MaxIterations(options)) &&
                    // Ipopt relaxes every bound by bound_relax_factor * max(1, |bound|) (1e-8):
                    // HS071 then ends 2.5e-7 below its constraint bound 25 (infeasible for
                    // constraint_tol 1e-8) and is evaluated at x1 = 1 - 1e-8 below its variable
                    // bound 1. Without relaxation the problem is only evaluated inside its box and
                    // constraint_tol means what it says.
                    ipopt_options->SetNumericValue("bound_relax_factor", 0.0);
    if (!ok) {
      std::ostringstream msg;
      msg << "invalid ipopt option value (tol = ftol_rel = " << options.ftol_rel
          << " and constr_viol_tol = constraint_tol = " << options.constraint_tol
          << " must be positive)";
      return msg.str();
    }
    return SetAcceptableOptions(options, ipopt_options);
  }

  // The acceptable-level termination (SolverOptions, with Ipopt's defaults). The robust
  // problems need it: their sampled plants make the objective cliffy (a plant that swings
  // past sim.max_attitude next to ok points 4e-4 relative away), so the limited-memory
  // Ipopt never meets tol = 1e-6: on the circle its scaled optimality error fell to
  // 3.4e-4..3.8e-3 for four iterations at 16.5327, then rose to O(1) again along the cliff.
  static std::string SetAcceptableOptions(const opt::SolverOptions& o,
                                          Ipopt::OptionsList* ipopt_options) {
    const bool ok =
        ipopt_options->SetNumericValue("acceptable_tol", o.acceptable_tol) &&
        ipopt_options->SetIntegerValue("acceptable_iter", o.acceptable_iter) &&
        ipopt_options->SetNumericValue("acceptable_dual_inf_tol", o.acceptable_dual_inf_tol) &&
        ipopt_options->SetNumericValue("acceptable_constr_viol_tol",
                                       o.acceptable_constr_viol_tol) &&
        ipopt_options->SetNumericValue("acceptable_obj_change_tol", o.acceptable_obj_change_tol);
    if (ok) return "";
    std::ostringstream msg;
    msg << "invalid ipopt acceptable-level option (acceptable_tol = " << o.acceptable_tol
        << ", acceptable_dual_inf_tol = " << o.acceptable_dual_inf_tol
        << " and acceptable_constr_viol_tol = " << o.acceptable_constr_viol_tol
        << " must be positive; acceptable_iter = " << o.acceptable_iter
        << " and acceptable_obj_change_tol = " << o.acceptable_obj_change_tol << " not negative)";
    return msg.str();
  }

  static void Run(const opt::Problem& problem, const opt::SolverOptions& options,
                  const opt::EvaluationObserver& observer, const Eigen::VectorXd* x0,
                  Clock::time_point start_time, opt::SolverSummary* summary) {
    summary->status = opt::TerminationStatus::kFailure;
    Eigen::VectorXd start;
    summary->message = CheckProblem(problem, options, x0, &start);
    if (!summary->message.empty()) return;

    // Taken before the application exists and released after it is gone (declared first,
    // destroyed last): constructing and destroying it runs Ipopt/MUMPS code too.
    std::unique_lock<std::mutex> ipopt_lock(IpoptMutex());
    // A separate application (options, journalist, MUMPS instance) per solve. No console
    // journal: nothing reaches stdout.
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app =
        new Ipopt::IpoptApplication(/*create_console_out=*/false);
    summary->message = SetOptions(options, &*app->Options());
    if (!summary->message.empty()) return;
    // An empty file name: never read an ipopt.opt from the working directory, so the same
    // input always gives the same result.
    Ipopt::ApplicationReturnStatus status = app->Initialize("");
    if (status != Ipopt::Solve_Succeeded) {
      summary->message =
          std::string("ipopt initialization failed: ") + ApplicationReturnStatusName(status);
      return;
    }

    ProblemTnlp* tnlp = new ProblemTnlp(problem, options, observer, start, start_time, ipopt_lock);
    Ipopt::SmartPtr<Ipopt::TNLP> tnlp_ptr = tnlp;  // owns tnlp
    status = app->OptimizeTNLP(tnlp_ptr);

    summary->evaluations = tnlp->evaluations();
    summary->gradient_evaluations = tnlp->evaluations();  // every evaluation has gradients
    summary->iterations = tnlp->iterations();
    summary->initial_objective = tnlp->initial_objective();
    tnlp->tracker().FillSummary(summary);
    SetStatus(status, *tnlp, options, summary);
  }

  // Ipopt's return status (and our own reasons to stop) as the summary's.
  static void SetStatus(Ipopt::ApplicationReturnStatus status, const ProblemTnlp& tnlp,
                        const opt::SolverOptions& options, opt::SolverSummary* summary) {
    const std::string ipopt_status = ApplicationReturnStatusName(status);
    if (tnlp.failed()) {
      summary->status = opt::TerminationStatus::kFailure;
      summary->message = tnlp.error() + " (ipopt: " + ipopt_status + ")";
      return;
    }
    switch (status) {
      case Ipopt::Solved_To_Acceptable_Level:
        summary->status = opt::TerminationStatus::kAcceptable;
        summary->message = ipopt_status;
        return;
      case Ipopt::Solve_Succeeded:
      // Square problems (as many equality constraints as free variables) end so on success.
      case Ipopt::Feasible_Point_Found:
        summary->status = opt::TerminationStatus::kConverged;
        summary->message = ipopt_status;
        return;
      case Ipopt::Maximum_Iterations_Exceeded:
        summary->status = opt::TerminationStatus::kMaxEvaluations;
        summary->message =
            ipopt_status + " (max_iter = " + std::to_string(MaxIterations(options)) + ")";
        return;
      case Ipopt::Maximum_CpuTime_Exceeded:
        summary->status = opt::TerminationStatus::kMaxTime;
        summary->message = ipopt_status;
        return;
      case Ipopt::Infeasible_Problem_Detected:
        summary->status = opt::TerminationStatus::kInfeasible;
        summary->message = ipopt_status;
        return;
      default:
        break;
    }
    // A limit refuses evaluations and stops the next intermediate_callback, so Ipopt may end
    // with User_Requested_Stop or, when a refused evaluation came first, with an evaluation
    // error status; either way the limit is the cause.
    if (tnlp.stop_reason()) {
      summary->status = *tnlp.stop_reason();
      summary->message = LimitMessage(summary->status, options) + " (ipopt: " + ipopt_status + ")";
      return;
    }
    summary->status = opt::TerminationStatus::kFailure;
    summary->message = "ipopt: " + ipopt_status;
  }
};

}  // namespace

std::unique_ptr<opt::Solver> MakeIpoptSolver() { return std::make_unique<IpoptSolver>(); }

}  // namespace tiltopt::solvers
