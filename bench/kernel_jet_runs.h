// bench_kernel's part 3 (gradients): one flight with k Jet directions and one plain flight.
#pragma once

#include "tiltopt/core/config.h"

namespace tiltopt_bench {

// RunClosedLoop on `c` with ceres::Jet<double, k>, the k directions seeded on the
// controller's 16 gains (k = 1, 4, 8 or 16), no trajectory observer.
void RunSeededJetFlight(int k, const tiltopt::Config& c);
// The same flight in double.
void RunPlainFlight(const tiltopt::Config& c);

}  // namespace tiltopt_bench
