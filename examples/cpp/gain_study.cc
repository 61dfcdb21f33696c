// A gain study written against tiltopt's public API: load a YAML config, move the attitude
// loop's closed-loop pole, simulate each design and print a table.
//
// The attitude PD (26) closes each axis as s^3 + k1 s^2 + k2 s + k3; a triple pole at -p is
// (s + p)^3, i.e. k1 = 3 p, k2 = 3 p^2, k3 = p^3 (the default gains are p = 20).
//
// usage: gain_study [CONFIG] [POLE...]    (default: built-in config, poles 10 15 20 25 30)
#include <tiltopt/core/simulate.h>
#include <tiltopt/io/config_io.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  const std::string path = argc > 1 ? argv[1] : "";
  std::vector<double> poles;
  for (int i = 2; i < argc; ++i) poles.push_back(std::atof(argv[i]));
  if (poles.empty()) poles = {10, 15, 20, 25, 30};

  tiltopt::Config base;
  tiltopt::io::ConfigError error;
  if (!tiltopt::io::LoadConfig(path, {}, &base, &error)) {
    std::fprintf(stderr, "gain_study: %s\n", error.ToString().c_str());
    return 2;
  }

  std::printf("%8s %10s %10s %10s %10s %12s %12s %14s\n", "pole", "k1", "k2", "k3", "status",
              "sup_error", "ise", "max_rotor");
  int failed = 0;
  for (const double p : poles) {
    tiltopt::Config config = base;
    config.controller.attitude.k1.setConstant(3 * p);
    config.controller.attitude.k2.setConstant(3 * p * p);
    config.controller.attitude.k3.setConstant(p * p * p);
    std::string why;
    if (!tiltopt::IsValid(config, &why)) {
      std::fprintf(stderr, "gain_study: pole %g: %s\n", p, why.c_str());
      return 2;
    }
    const tiltopt::RunSummary s = tiltopt::Simulate(config);
    if (s.status != tiltopt::RunStatus::kOk) ++failed;
    std::printf("%8g %10g %10g %10g %10s %12.6g %12.6g %14.6g\n", p, 3 * p, 3 * p * p, p * p * p,
                tiltopt::RunStatusName(s.status), s.sup_error, s.ise, s.max_rotor_speed);
  }
  std::printf("%zu designs, %d failed\n", poles.size(), failed);
  return 0;
}
