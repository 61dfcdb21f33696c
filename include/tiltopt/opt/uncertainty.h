// Uncertain parameters of a problem: distributions over config keys, seeded draws, and the
// aggregates of a metric over the sampled plants.
//
// One parser and one sampler for everything that draws plants: `tiltopt sensitivity
// --dist`, a problem's `uncertainty:` block (optimization over the same N sampled plants at
// every evaluation: common random numbers) and its `verify:` block (held-out plants after
// the solve). Sample i depends on (seed, i) alone, never on threads or on other samples.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "tiltopt/core/types.h"

namespace tiltopt::opt {

// The distribution of one uncertain config value.
struct Distribution {
  enum class Kind {
    kNormal,          // normal:MEAN:SD
    kUniform,         // uniform:LO:HI
    kNormalRelative,  // normal_rel:SD_FRACTION, mean = the config value, sd = fraction * |mean|
  };
  std::string key;  // config dot path, as for --set (e.g. vehicle.inertia[0])
  Kind kind = Kind::kNormalRelative;
  double a = 0.0, b = 0.05;  // (mean, sd), (lo, hi) or (sd fraction, unused)
  std::string spec;          // the SPEC text, as given
};

// Parses "KEY=SPEC" (the --dist form). The key is checked later, against a config.
bool ParseDistribution(const std::string& text, Distribution* out, std::string* error);
// Parses SPEC alone ("normal:M:SD", "uniform:LO:HI", "normal_rel:F") for `key`.
bool ParseDistributionSpec(const std::string& key, const std::string& spec, Distribution* out,
                           std::string* error);

// Keys whose value must stay positive for a config to make sense (vehicle and plant
// parameters, gains, the period): a draw <= 0 is drawn again.
bool MustBePositive(const std::string& key);

// The values of sample `index` (>= 0), one per distribution, in order, from
// std::mt19937_64 seeded by seed_seq{seed (two 32-bit halves), index}; `nominal[k]` is the
// config value of distribution k (the mean of normal_rel). A value <= 0 of a MustBePositive
// key is drawn again, up to 1000 times; then it is NaN (the sample is invalid).
std::vector<double> DrawSample(const std::vector<Distribution>& distributions,
                               const std::vector<double>& nominal, uint64_t seed, int index);

// How a metric of the sampled runs (the nominal run included) becomes one objective term.
struct Aggregate {
  enum class Kind { kMean, kMax, kCvar };
  Kind kind = Kind::kMean;
  double alpha = 0.0;  // cvar: the mean of the worst (1 - alpha) fraction, 0 <= alpha < 1
  std::string text = "mean";
};
// "mean", "max" or "cvar:ALPHA".
bool ParseAggregate(const std::string& text, Aggregate* out, std::string* error);

// The aggregate of v (non-empty). CVaR_alpha of M equally likely values: the mean of the
// worst k = (1 - alpha) M of them, the k-th counted with its fraction (Rockafellar and
// Uryasev's discrete form; alpha = 0 is the mean, alpha -> 1 the max). Piecewise smooth:
// the derivative is that of the values selected.
template <class T>
T AggregateValues(const std::vector<T>& v, const Aggregate& a) {
  const size_t m = v.size();
  if (a.kind == Aggregate::Kind::kMean) {
    T sum = T(0);
    for (const T& x : v) sum += x;
    return sum / static_cast<double>(m);
  }
  std::vector<size_t> order(m);
  std::iota(order.begin(), order.end(), size_t{0});
  // Stable: equal values keep their sample order, so the result is reproducible.
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t i, size_t j) { return Value(v[i]) > Value(v[j]); });
  if (a.kind == Aggregate::Kind::kMax) return v[order[0]];
  const double k = std::max(1.0, (1.0 - a.alpha) * static_cast<double>(m));
  T sum = T(0);
  double taken = 0.0;
  for (size_t i = 0; i < m && taken < k; ++i) {
    const double w = std::min(1.0, k - taken);
    sum += w * v[order[i]];
    taken += w;
  }
  return sum / k;
}

// The Kreisselmeier-Steinhauser soft minimum KS(v) = -ln(sum_k exp(-rho v_k)) / rho of the
// values added, accumulated in one pass and shifted by the running minimum m so that no
// exponential overflows: KS = m - ln(sum_k exp(-rho (v_k - m))) / rho. Smooth in every
// v_k, and min v - ln(K) / rho <= KS <= min v for K values (conservative: KS >= 0 implies
// every v_k >= 0). One value: KS = v exactly.
template <class T>
class SoftMin {
 public:
  explicit SoftMin(double rho) : rho_(rho) {}
  void Add(const T& v) {
    using std::exp;
    if (count_ == 0) {
      min_ = v;
      sum_ = T(1);
    } else if (Value(v) < Value(min_)) {
      sum_ = sum_ * exp(rho_ * (v - min_)) + T(1);
      min_ = v;
    } else {
      sum_ += exp(-rho_ * (v - min_));
    }
    ++count_;
  }
  long count() const { return count_; }
  T Result() const {
    using std::log;
    return min_ - log(sum_) / rho_;
  }

 private:
  double rho_;
  long count_ = 0;
  T min_ = T(0), sum_ = T(0);
};

// A problem's `uncertainty:` block (samples = 0: the nominal plant only) or `verify:`
// block. The distributions' keys are config dot paths (opt::SetConfigParameter).
struct UncertaintySpec {
  // The most sampled plants an evaluation may fly (each evaluation simulates every one of
  // them), and the most held-out plants of a verification: bounds on a run's time and memory
  // that a typo (one zero too many) cannot get past.
  static constexpr int kMaxSamples = 10000;
  static constexpr int kMaxVerifySamples = 1000000;
  int samples = 0;
  uint64_t seed = 1;
  std::vector<Distribution> distributions;
  Aggregate aggregate;  // uncertainty only
};

// normal_rel:0.05 on the true vehicle's parameters (plant.mass, plant.inertia[0..2],
// plant.thrust_coefficient, plant.drag_coefficient, plant.arm_length); the controller keeps
// its nominal vehicle.* model.
std::vector<Distribution> DefaultPlantDistributions();

}  // namespace tiltopt::opt
