// The runs of bench_kernel's part 3, in a file of their own. (Jet timings move by 15 % and
// more with where the binary's code and stack land, for the same source: docs/speed.md,
// "Gradients". An earlier binary in which these runs sat in bench_kernel.cc took 31 ms for k = 4
// against 20 ms; a rebuild of that same source did not, so the move is not a speed-up.)
#include "kernel_jet_runs.h"

#include <ceres/jet.h>

#include <stdexcept>
#include <vector>

#include "tiltopt/core/simulation.h"

namespace tiltopt_bench {
namespace {

// A model whose k Jet directions are seeded on the controller's 16 gains, as a gain problem
// seeds them (the list's last field, the gait amplitude, is reached only for k > 16): the
// gait carries no derivative, so the tilt terms come from the double model
// (ClosedLoop::GaitTiltTerms).
template <int K>
tiltopt::ClosedLoop<ceres::Jet<double, K>> SeededModel(const tiltopt::Config& c) {
  using J = ceres::Jet<double, K>;
  tiltopt::ControllerParams<J> k =
      tiltopt::ControllerParams<J>::FromConfig(c.controller, c.reference);
  tiltopt::Gait<J> gait = tiltopt::Gait<J>::FromConfig(c.gait);
  std::vector<J*> fields;
  for (int i = 0; i < 3; ++i) {
    fields.push_back(&k.attitude_k1[i]);
    fields.push_back(&k.attitude_k2[i]);
    fields.push_back(&k.attitude_k3[i]);
  }
  fields.insert(fields.end(),
                {&k.altitude_k1, &k.altitude_k2, &k.altitude_k3, &k.position_k1[0],
                 &k.position_k2[0], &k.position_k1[1], &k.position_k2[1], &gait.amplitude});
  for (int j = 0; j < K; ++j) fields[static_cast<size_t>(j) % fields.size()]->v[j] = 1.0;
  const tiltopt::Vehicle<J> v = tiltopt::Vehicle<J>::FromConfig(c.vehicle);
  return tiltopt::ClosedLoop<J>(v, gait, k, tiltopt::Reference<J>::FromConfig(c.reference),
                                c.sim.settle_time,
                                tiltopt::Plant<J>::FromConfig(c.plant, c.vehicle));
}

template <int K>
void RunJets(const tiltopt::Config& c) {
  const auto model = SeededModel<K>(c);
  tiltopt::RunClosedLoop(model, model.InitialState(c.initial),
                         tiltopt::RunOptions::FromConfig(c.sim), [](double, const auto&) {});
}

}  // namespace

void RunSeededJetFlight(int k, const tiltopt::Config& c) {
  switch (k) {
    case 1:
      return RunJets<1>(c);
    case 4:
      return RunJets<4>(c);
    case 8:
      return RunJets<8>(c);
    case 16:
      return RunJets<16>(c);
    default:
      throw std::invalid_argument("RunSeededJetFlight: k is 1, 4, 8 or 16");
  }
}

void RunPlainFlight(const tiltopt::Config& c) {
  const auto model = tiltopt::ClosedLoop<double>::FromConfig(c);
  tiltopt::RunClosedLoop(model, model.InitialState(c.initial),
                         tiltopt::RunOptions::FromConfig(c.sim), [](double, const auto&) {});
}

}  // namespace tiltopt_bench
