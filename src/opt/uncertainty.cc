#include "tiltopt/opt/uncertainty.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

namespace tiltopt::opt {
namespace {

bool ParseNumber(const std::string& text, double* v) {
  if (text.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size() && std::isfinite(*v);
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t p = s.find(sep, start);
    out.push_back(s.substr(start, p == std::string::npos ? std::string::npos : p - start));
    if (p == std::string::npos) break;
    start = p + 1;
  }
  return out;
}

constexpr char kSpecForms[] = "KEY=normal:MEAN:SD, KEY=uniform:LO:HI or KEY=normal_rel:SD_FRACTION";

}  // namespace

bool ParseDistributionSpec(const std::string& key, const std::string& spec, Distribution* out,
                           std::string* error) {
  const std::string text = key + "=" + spec;
  Distribution d;
  d.key = key;
  d.spec = spec;
  const std::vector<std::string> parts = Split(spec, ':');
  auto numbers = [&](size_t n) {
    if (parts.size() != n + 1) return false;
    double* dst[2] = {&d.a, &d.b};
    for (size_t i = 0; i < n; ++i) {
      if (!ParseNumber(parts[i + 1], dst[i])) return false;
    }
    return true;
  };
  if (parts[0] == "normal" && numbers(2)) {
    d.kind = Distribution::Kind::kNormal;
    if (d.b < 0) {
      *error = "'" + text + "': the standard deviation must not be negative";
      return false;
    }
  } else if (parts[0] == "uniform" && numbers(2)) {
    d.kind = Distribution::Kind::kUniform;
    if (!(d.a < d.b)) {
      *error = "'" + text + "': uniform needs LO < HI";
      return false;
    }
  } else if (parts[0] == "normal_rel" && numbers(1)) {
    d.kind = Distribution::Kind::kNormalRelative;
    d.b = 0.0;
    if (d.a < 0) {
      *error = "'" + text + "': the standard deviation fraction must not be negative";
      return false;
    }
  } else {
    *error = "'" + text + "': expected " + kSpecForms + " (numbers finite)";
    return false;
  }
  *out = d;
  return true;
}

bool ParseDistribution(const std::string& text, Distribution* out, std::string* error) {
  const size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0) {
    *error = "'" + text + "': expected " + kSpecForms;
    return false;
  }
  return ParseDistributionSpec(text.substr(0, eq), text.substr(eq + 1), out, error);
}

bool MustBePositive(const std::string& key) {
  for (const char* prefix :
       {"vehicle.", "plant.mass", "plant.arm_length", "plant.gravity", "plant.thrust_coefficient",
        "plant.drag_coefficient", "plant.inertia", "controller.attitude.", "controller.altitude.",
        "controller.position.", "gait.period"}) {
    if (key.rfind(prefix, 0) == 0) return true;
  }
  return false;
}

std::vector<double> DrawSample(const std::vector<Distribution>& distributions,
                               const std::vector<double>& nominal, uint64_t seed, int index) {
  // The stream of sample i depends on (seed, i) alone, never on which thread draws it or on
  // how many samples came before.
  std::seed_seq seq{static_cast<uint32_t>(seed & 0xffffffffu), static_cast<uint32_t>(seed >> 32),
                    static_cast<uint32_t>(index)};
  std::mt19937_64 rng(seq);
  std::vector<double> values;
  for (size_t k = 0; k < distributions.size(); ++k) {
    const Distribution& d = distributions[k];
    double v = std::numeric_limits<double>::quiet_NaN();
    for (int attempt = 0; attempt < 1000; ++attempt) {
      switch (d.kind) {
        case Distribution::Kind::kNormal:
          v = std::normal_distribution<double>(d.a, d.b)(rng);
          break;
        case Distribution::Kind::kUniform:
          v = std::uniform_real_distribution<double>(d.a, d.b)(rng);
          break;
        case Distribution::Kind::kNormalRelative:
          v = std::normal_distribution<double>(nominal[k], d.a * std::abs(nominal[k]))(rng);
          break;
      }
      if (!MustBePositive(d.key) || v > 0) break;
      v = std::numeric_limits<double>::quiet_NaN();  // a non-positive mass, ... is drawn again
    }
    values.push_back(v);
  }
  return values;
}

bool ParseAggregate(const std::string& text, Aggregate* out, std::string* error) {
  Aggregate a;
  a.text = text;
  if (text == "mean") {
    a.kind = Aggregate::Kind::kMean;
  } else if (text == "max") {
    a.kind = Aggregate::Kind::kMax;
  } else if (text.rfind("cvar:", 0) == 0 && ParseNumber(text.substr(5), &a.alpha) &&
             a.alpha >= 0.0 && a.alpha < 1.0) {
    a.kind = Aggregate::Kind::kCvar;
  } else {
    *error = "'" + text + "': expected mean, max or cvar:ALPHA with 0 <= ALPHA < 1";
    return false;
  }
  *out = a;
  return true;
}

std::vector<Distribution> DefaultPlantDistributions() {
  std::vector<Distribution> out;
  for (const char* key :
       {"plant.mass", "plant.inertia[0]", "plant.inertia[1]", "plant.inertia[2]",
        "plant.thrust_coefficient", "plant.drag_coefficient", "plant.arm_length"}) {
    Distribution d;
    d.key = key;
    d.kind = Distribution::Kind::kNormalRelative;
    d.a = 0.05;
    d.spec = "normal_rel:0.05";
    out.push_back(d);
  }
  return out;
}

}  // namespace tiltopt::opt
