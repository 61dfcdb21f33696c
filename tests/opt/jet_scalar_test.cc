// The model's scalar helpers (core/types.h) on ceres::Jet, against ceres' own functions.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "tiltopt/core/types.h"

namespace tiltopt {
namespace {

// Atan2 on Jets: the angle of the double Atan2 (so a Jet run's values are the double run's)
// and ceres' atan2 derivative bit for bit, which is (x dy - y dx) / (x^2 + y^2) (to 1e-15 of
// derivatives of order one: the closed form rounds in its own order). In all four quadrants
// and on an axis (x <= 0 takes glibc's atan2 in the double Atan2 as well).
TEST(JetScalar, Atan2TakesTheDoubleAngleAndCeresDerivative) {
  using Jet = ceres::Jet<double, 3>;
  const double points[][2] = {{0.3, 2.0}, {-0.7, 0.4}, {1.5, -0.2}, {-0.1, -3.0}, {0.8, 0.0}};
  for (const auto& p : points) {
    Jet y(p[0]), x(p[1]);
    y.v << 1.0, 0.0, 0.5;
    x.v << 0.0, 1.0, -2.0;
    const Jet ours = Atan2(y, x), theirs = ceres::atan2(y, x);
    EXPECT_EQ(ours.a, Atan2(p[0], p[1])) << p[0] << ", " << p[1];
    // glibc's atan and atan2 are within an ulp of the true angle: the same angle.
    EXPECT_NEAR(ours.a, theirs.a, 4.0 * std::numeric_limits<double>::epsilon());
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(ours.v[j], theirs.v[j]) << p[0] << ", " << p[1] << ", direction " << j;
      const double closed_form = (x.a * y.v[j] - y.a * x.v[j]) / (x.a * x.a + y.a * y.a);
      EXPECT_NEAR(ours.v[j], closed_form, 1e-15) << p[0] << ", " << p[1] << ", direction " << j;
    }
  }
}

}  // namespace
}  // namespace tiltopt
