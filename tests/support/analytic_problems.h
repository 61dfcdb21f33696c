// Analytic optimization problems with known optima, as opt::Problem, for the back-end tests.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cmath>
#include <initializer_list>
#include <string>
#include <vector>

#include "tiltopt/opt/problem.h"

namespace tiltopt::testing {

// A dynamic vector of the given entries, filled one by one. (A fixed-size Vector2d, or a Map
// of the list, copied into a VectorXd trips GCC 12's -Warray-bounds in the AVX build,
// TILTOPT_ARCH: Eigen's 4-wide copy, which it guards by the size at run time, reads as out
// of bounds to the compiler.)
inline Eigen::VectorXd Vec(std::initializer_list<double> entries) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(entries.size()));
  Eigen::Index i = 0;
  for (const double e : entries) v[i++] = e;
  return v;
}

// Rosenbrock f = (1 - x)^2 + 100 (y - x^2)^2 from (-1.2, 1).
//  - unconstrained: minimum 0 at (1, 1);
//  - with the disk constraint x^2 + y^2 <= 1 (`disk`): minimum 0.045674 at
//    (0.786415, 0.617698), the constraint active (a classic fmincon example);
//  - residual form r = (10 (y - x^2), 1 - x), f = r.r (so 1/2 |r|^2 = f / 2); with the bound
//    x <= 0.5 (`upper_x`): minimum f = 0.25 at (0.5, 0.25), the bound active.
class Rosenbrock : public opt::Problem {
 public:
  explicit Rosenbrock(bool disk = false, double upper_x = opt::kInfinity)
      : disk_(disk), upper_x_(upper_x) {}
  int num_variables() const override { return 2; }
  int num_constraints() const override { return disk_ ? 1 : 0; }
  std::vector<std::string> variable_names() const override { return {"x", "y"}; }
  std::vector<std::string> constraint_names() const override {
    return disk_ ? std::vector<std::string>{"disk"} : std::vector<std::string>{};
  }
  Eigen::VectorXd lower_bounds() const override { return Vec({-3, -3}); }
  Eigen::VectorXd upper_bounds() const override { return Vec({std::min(3.0, upper_x_), 3}); }
  Eigen::VectorXd constraint_lower_bounds() const override {
    return Eigen::VectorXd::Constant(num_constraints(), -opt::kInfinity);
  }
  Eigen::VectorXd constraint_upper_bounds() const override {
    return Eigen::VectorXd::Constant(num_constraints(), 1.0);
  }
  Eigen::VectorXd initial_point() const override { return Vec({-1.2, 1.0}); }
  bool has_gradients() const override { return true; }
  opt::Evaluation Evaluate(const Eigen::VectorXd& v, bool gradients) const override {
    ++evaluations;
    const double x = v[0], y = v[1];
    opt::Evaluation e;
    e.objective = (1 - x) * (1 - x) + 100 * (y - x * x) * (y - x * x);
    e.constraints = Eigen::VectorXd(num_constraints());
    if (disk_) e.constraints[0] = x * x + y * y;
    if (gradients) {
      e.objective_gradient = Vec({-2 * (1 - x) - 400 * x * (y - x * x), 200 * (y - x * x)});
      e.constraint_jacobian = Eigen::MatrixXd(num_constraints(), 2);
      if (disk_) e.constraint_jacobian << 2 * x, 2 * y;
    }
    e.status = "ok";
    return e;
  }
  int num_residuals() const override { return 2; }
  bool EvaluateResiduals(const Eigen::VectorXd& v, Eigen::VectorXd* r,
                         Eigen::MatrixXd* jacobian) const override {
    ++evaluations;
    const double x = v[0], y = v[1];
    *r = Vec({10 * (y - x * x), 1 - x});
    if (jacobian) {
      *jacobian = Eigen::Matrix2d();
      *jacobian << -20 * x, 10, -1, 0;
    }
    return true;
  }
  mutable std::atomic<int> evaluations{0};

 private:
  bool disk_;
  double upper_x_;
};

// Rosenbrock whose evaluation number `raise_at` raises *stop while it runs, as a signal
// during a long simulation would, and returns what such a cut-short evaluation may hold: a
// value below any real one (objective -1e9, residuals 0, constraints satisfied). A back-end
// must drop it: not the best point, not seen by the observer.
class StopRaisingRosenbrock : public Rosenbrock {
 public:
  StopRaisingRosenbrock(std::atomic<bool>* stop, int raise_at, bool disk = false)
      : Rosenbrock(disk), stop_(stop), raise_at_(raise_at) {}
  opt::Evaluation Evaluate(const Eigen::VectorXd& v, bool gradients) const override {
    opt::Evaluation e = Rosenbrock::Evaluate(v, gradients);
    if (evaluations.load() == raise_at_) {
      *stop_ = true;
      e.objective = -1e9;
      e.constraints.setZero();
    }
    return e;
  }
  bool EvaluateResiduals(const Eigen::VectorXd& v, Eigen::VectorXd* r,
                         Eigen::MatrixXd* jacobian) const override {
    const bool ok = Rosenbrock::EvaluateResiduals(v, r, jacobian);
    if (evaluations.load() == raise_at_) {
      *stop_ = true;
      r->setZero();
    }
    return ok;
  }

 private:
  std::atomic<bool>* stop_;
  int raise_at_;
};

// Hock-Schittkowski 71 (Ipopt's example): min x1 x4 (x1 + x2 + x3) + x3 subject to
// x1 x2 x3 x4 >= 25, x1^2 + x2^2 + x3^2 + x4^2 = 40, 1 <= x <= 5, from (1, 5, 5, 1).
// Minimum 17.0140173 at (1, 4.7429994, 3.8211503, 1.3794082); both constraints and the
// bound x1 >= 1 are active.
class Hs071 : public opt::Problem {
 public:
  int num_variables() const override { return 4; }
  int num_constraints() const override { return 2; }
  std::vector<std::string> variable_names() const override { return {"x1", "x2", "x3", "x4"}; }
  std::vector<std::string> constraint_names() const override { return {"product", "sphere"}; }
  Eigen::VectorXd lower_bounds() const override { return Eigen::VectorXd::Constant(4, 1.0); }
  Eigen::VectorXd upper_bounds() const override { return Eigen::VectorXd::Constant(4, 5.0); }
  Eigen::VectorXd constraint_lower_bounds() const override { return Vec({25, 40}); }
  Eigen::VectorXd constraint_upper_bounds() const override { return Vec({opt::kInfinity, 40}); }
  Eigen::VectorXd initial_point() const override { return Vec({1, 5, 5, 1}); }
  bool has_gradients() const override { return true; }
  opt::Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override {
    ++evaluations;
    opt::Evaluation e;
    e.objective = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2];
    e.constraints = Vec({x.prod(), x.squaredNorm()});
    if (gradients) {
      e.objective_gradient = Vec({x[3] * (2 * x[0] + x[1] + x[2]), x[0] * x[3], x[0] * x[3] + 1,
                                  x[0] * (x[0] + x[1] + x[2])});
      e.constraint_jacobian = Eigen::MatrixXd(2, 4);
      e.constraint_jacobian << x[1] * x[2] * x[3], x[0] * x[2] * x[3], x[0] * x[1] * x[3],
          x[0] * x[1] * x[2], 2 * x[0], 2 * x[1], 2 * x[2], 2 * x[3];
    }
    e.status = "ok";
    return e;
  }
  mutable std::atomic<int> evaluations{0};
};

inline const Eigen::Vector4d kHs071Optimum(1.0, 4.7429994, 3.8211503, 1.3794082);
inline constexpr double kHs071Objective = 17.0140173;

}  // namespace tiltopt::testing
