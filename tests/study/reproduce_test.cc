// `reproduce` regression: the paper's claims 1, 3 and 5 on the line reference with the
// default gains and the settings of configs/paper/ (README), and Fig. 4 as in the core test.
#include "tiltopt/study/reproduce.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace tiltopt {
namespace {

study::Reproduction LineReproduction() {
  study::ReproduceOptions o;
  o.configs_dir = std::string(TILTOPT_SOURCE_DIR) + "/configs/paper";
  o.references = {"line"};
  study::Reproduction r;
  io::ConfigError error;
  EXPECT_TRUE(study::Reproduce(o, &r, &error)) << error.ToString();
  return r;
}

const study::Reproduction& Line() {
  static const study::Reproduction r = LineReproduction();
  return r;
}

const study::Claim& ClaimNumber(const study::Reproduction& r, int n) {
  for (const study::Claim& c : r.claims) {
    if (c.number == n) return c;
  }
  static const study::Claim none;
  ADD_FAILURE() << "no claim " << n;
  return none;
}

TEST(Reproduce, RunsEveryLineExperiment) {
  const study::Reproduction& r = Line();
  // 15 setpoint runs (5 rho x 3 decouplers), 3 gaits x 3 decouplers over time, 2 gaits x 3
  // decouplers x 12 periods.
  EXPECT_EQ(r.runs, 15 + 9 + 72);
  ASSERT_EQ(r.sweeps.size(), 2u);
  EXPECT_EQ(r.sweeps[0].figure, "fig8");
  EXPECT_EQ(r.sweeps[1].figure, "fig9");
  ASSERT_EQ(r.series.size(), 3u);
  EXPECT_EQ(r.series[0].figure, "fig5");
  EXPECT_TRUE(ClaimNumber(r, 6).holds) << ClaimNumber(r, 6).evidence;  // nothing diverged
}

// Fig. 4 to the printed two decimals (half a unit of the last digit), as tests/core.
TEST(Reproduce, Fig4MatchesThePrintedValues) {
  const study::Reproduction& r = Line();
  ASSERT_EQ(r.fig4.size(), 15u);
  for (const study::Fig4Point& p : r.fig4) {
    if (p.decoupler == 2) continue;  // the exact decoupler: not in the paper
    EXPECT_NEAR(p.run.final_error[0], p.paper[0], 0.005) << p.label;
    EXPECT_NEAR(p.run.final_error[1], p.paper[1], 0.005) << p.label;
  }
}

TEST(Reproduce, Claim1ModifiedDecouplerReducesSetpointErrorZeroAtRhoZero) {
  const study::Claim& c = ClaimNumber(Line(), 1);
  EXPECT_TRUE(c.holds) << c.evidence;
  // Independently of the claim's own bookkeeping: pair the points here.
  const study::Reproduction& r = Line();
  for (int i = 0; i < 5; ++i) {
    const study::Fig4Point &a = r.fig4[i], &b = r.fig4[i + 5];
    ASSERT_EQ(a.rho, b.rho);
    const double ea = a.run.final_error.head<2>().norm(), eb = b.run.final_error.head<2>().norm();
    if (a.rho == 0.0) {
      EXPECT_LT(ea, 1e-6);
      EXPECT_LT(eb, 1e-6);
    } else {
      EXPECT_LT(eb, ea) << "rho " << a.rho;
    }
  }
}

TEST(Reproduce, Claim5ContinuousSwitchBeatsInstantAtEveryPeriod) {
  const study::Reproduction& r = Line();
  EXPECT_TRUE(ClaimNumber(r, 5).holds) << ClaimNumber(r, 5).evidence;
  const study::PeriodSweep &inst = r.sweeps[0], &cont = r.sweeps[1];
  ASSERT_EQ(inst.gait, "cat_trot_instant");
  ASSERT_EQ(cont.gait, "cat_trot_continuous");
  for (int d = 0; d < 2; ++d) {
    for (size_t k = 0; k < inst.periods.size(); ++k) {
      EXPECT_LT(cont.run[d][k].sup_error, inst.run[d][k].sup_error)
          << study::kDecouplers[d] << " T = " << inst.periods[k];
    }
  }
}

// Claim 3 holds on three of the four line curves over 0.5-6 s. The fourth, the continuous
// switch with the modified decoupler, rises up to T = 5.5 s and then saturates: its sup
// error at 6 s is within 3 % of the value at 5.5 s, slightly below it. REPORT.md states
// this; the claim as a whole is therefore reported as not holding.
TEST(Reproduce, Claim3LongerPeriodLargerErrorUpToTheSaturationOfOneCurve) {
  const study::Reproduction& r = Line();
  for (const study::PeriodSweep& w : r.sweeps) {
    for (int d = 0; d < 2; ++d) {
      const bool saturating = w.gait == "cat_trot_continuous" && d == 1;
      const size_t n = w.periods.size();
      for (size_t k = 1; k < n; ++k) {
        if (saturating && k == n - 1) {
          EXPECT_NEAR(w.run[d][k].sup_error / w.run[d][k - 1].sup_error, 1.0, 0.03);
          continue;
        }
        EXPECT_GT(w.run[d][k].sup_error, w.run[d][k - 1].sup_error)
            << w.gait << " " << study::kDecouplers[d] << " T = " << w.periods[k];
      }
    }
  }
  EXPECT_FALSE(ClaimNumber(r, 3).holds);
}

// Claim 7 (not the paper's): the exact decoupler's setpoint errors vanish (checked here from
// the runs, below 1e-6 m) and its sup error over time is below the modified decoupler's on
// every line flight; its runs fly the modified decoupler's configs with the decoupler
// switched.
TEST(Reproduce, Claim7ExactDecouplerColumn) {
  const study::Reproduction& r = Line();
  const study::Claim& c = ClaimNumber(r, 7);
  EXPECT_TRUE(c.holds) << c.evidence;
  int exact_points = 0;
  for (const study::Fig4Point& p : r.fig4) {
    if (p.decoupler != 2) continue;
    ++exact_points;
    EXPECT_EQ(p.label[0], 'C');
    EXPECT_LT(p.run.final_error.head<2>().norm(), 1e-6) << p.label;
  }
  EXPECT_EQ(exact_points, 5);
  for (const study::ErrorSeries& s : r.series) {
    EXPECT_EQ(s.config[2], s.config[1]);
    EXPECT_LT(s.run[2].sup_error, s.run[1].sup_error) << s.gait;
    EXPECT_FALSE(s.t[2].empty());
  }
  for (const study::PeriodSweep& w : r.sweeps) EXPECT_EQ(w.run[2].size(), w.periods.size());
}

// The third column reaches every CSV: headers name the exact decoupler.
TEST(Reproduce, EveryCsvHasTheExactColumn) {
  const study::Reproduction& r = Line();
  const std::string dir = ::testing::TempDir() + "/reproduce_exact_columns";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::string error;
  std::vector<std::string> warnings;
  ASSERT_TRUE(study::WriteReproduction(r, dir, &error, &warnings)) << error;
  auto first_line = [&](const std::string& name) {
    std::ifstream in(dir + "/" + name);
    std::string line;
    std::getline(in, line);
    return line;
  };
  EXPECT_NE(first_line("fig5.csv").find("e_X_exact[m],e_Y_exact[m]"), std::string::npos);
  EXPECT_NE(first_line("fig8.csv").find("sup_error_exact[m],status_exact"), std::string::npos);
  std::ifstream fig4(dir + "/fig4.csv");
  std::string text((std::istreambuf_iterator<char>(fig4)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\nC1,exact,0.65,,,"), std::string::npos) << text;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tiltopt
