// Running many independent evaluations (sweep points, multi-start runs, Monte Carlo
// samples) on all cores. Each index is evaluated exactly once; results go to slots chosen by
// the caller by index, so the outcome does not depend on the number of threads.
#pragma once

#include <functional>

namespace tiltopt {

// Calls body(i) for i in [0, n) on `jobs` threads (jobs <= 0: one per hardware thread,
// never more than n). `on_done(done_count)`, when set, is called after each completed
// index, serialized (never concurrently), from whichever thread finished it. body must not
// throw; an exception escaping it terminates the process.
void ParallelFor(int n, int jobs, const std::function<void(int)>& body,
                 const std::function<void(int)>& on_done = nullptr);

// The number of threads ParallelFor uses for `jobs` (<= 0: hardware threads) and n items.
int EffectiveJobs(int jobs, int n);

}  // namespace tiltopt
