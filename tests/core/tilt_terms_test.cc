// The tilt-dependent terms of the controller (TiltTerms, controller.h) computed in closed
// form, against generic linear algebra on the same matrices: the right inverse against
// M^T (M M^T)^-1 by Eigen's LU, the cofactors against 4x4 determinants, at tilt vectors
// that follow no pattern; and the cat-trot shortcut (one sin/cos pair) against four.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>

#include "tiltopt/core/controller.h"

namespace tiltopt {
namespace {

// sin is odd and cos even in IEEE libms: the cat-trot trig equals the general one exactly.
TEST(TiltTerms, CatTrotTrigIsTheGeneralTrigBitForBit) {
  for (int k = -1500; k <= 1500; k += 7) {
    const double rho = 1e-3 * k + 1e-7;
    const TiltTrig<double> a = TiltTrig<double>::CatTrot(rho);
    const TiltTrig<double> b = TiltTrig<double>::Of(Eigen::Vector4d(-rho, -rho, rho, rho));
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(a.s[i], b.s[i]) << rho;
      EXPECT_EQ(a.c[i], b.c[i]) << rho;
    }
  }
}

// Closed forms and LU differ by rounding only: 1e-12 relative is ~1e4 ulps of the matrices'
// condition-scaled size, far below any wrong term (which changes entries at O(1) relative).
TEST(TiltTerms, ClosedFormsAgreeWithGenericLinearAlgebra) {
  const Vehicle<double> v = Vehicle<double>::FromConfig(VehicleConfig{});
  const Eigen::Vector4d tilts[] = {{0.3, -0.5, 0.2, 0.6},
                                   {-1.1, 0.05, 0.9, -0.4},
                                   {0.0, 0.0, 0.0, 0.0},
                                   {-0.65, -0.65, 0.65, 0.65},
                                   {1.3, 1.2, -1.4, 0.7}};
  for (const Eigen::Vector4d& alpha : tilts) {
    const TiltTerms<double> t = TiltTerms<double>::Compute(v, alpha);
    const Mat34<double>& m = t.torque_per_inertia;
    const Eigen::Matrix<double, 4, 3> generic =
        m.transpose() * (m * m.transpose()).partialPivLu().inverse();
    EXPECT_LE((t.right_inverse - generic).norm(), 1e-12 * generic.norm()) << alpha.transpose();
    EXPECT_LE((m * t.right_inverse - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    const Eigen::Vector4d xs[] = {{1, 0, 0, 0}, {0.3, -2, 0.7, 1.1}, {-5, 4, 2, -0.5}};
    for (const Eigen::Vector4d& x : xs) {
      Eigen::Matrix4d a;
      a.topRows<3>() = m;
      a.row(3) = x.transpose();
      const double scale = m.row(0).norm() * m.row(1).norm() * m.row(2).norm() * x.norm();
      EXPECT_NEAR(x.dot(t.last_row_cofactors), a.determinant(), 1e-12 * scale) << alpha.transpose();
    }
  }
}

TEST(TiltTerms, CatTrotTermsEqualTheGeneralOnes) {
  const Vehicle<double> v = Vehicle<double>::FromConfig(VehicleConfig{});
  for (double rho : {-1.2, -0.65, 0.0, 0.1, 0.65}) {
    const TiltTerms<double> a = TiltTerms<double>::CatTrot(v, rho);
    const TiltTerms<double> b =
        TiltTerms<double>::Compute(v, Eigen::Vector4d(-rho, -rho, rho, rho));
    EXPECT_EQ(a.alpha, b.alpha);
    EXPECT_EQ(a.thrust, b.thrust);
    EXPECT_EQ(a.right_inverse, b.right_inverse);
    EXPECT_EQ(a.last_row_cofactors, b.last_row_cofactors);
    EXPECT_EQ(a.hover_lateral_force, b.hover_lateral_force);
  }
}

}  // namespace
}  // namespace tiltopt
