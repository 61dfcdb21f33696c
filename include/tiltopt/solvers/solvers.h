// The optimizer back-ends. Each lives in its own library target (tiltopt_nlopt,
// tiltopt_ipopt, tiltopt_ceres) that links its solver library PRIVATE; this header names
// only our own types.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/opt/problem.h"

namespace tiltopt::solvers {

// NLopt: local derivative-free (cobyla, bobyqa, neldermead, sbplx), global (direct,
// direct_l, crs2, isres, mlsl with options.local_algorithm), gradient-based (slsqp, mma).
std::unique_ptr<opt::Solver> MakeNloptSolver();
// Ipopt (MUMPS), constraints as real constraints, exact gradients from the problem;
// algorithm: "ipopt".
std::unique_ptr<opt::Solver> MakeIpoptSolver();
// Ceres: nonlinear least squares on the problem's residuals, bounds only;
// algorithm: "levenberg_marquardt" or "dogleg".
std::unique_ptr<opt::Solver> MakeCeresSolver();

// Every back-end by name (target tiltopt_solvers, which links all three): "nlopt", "ipopt",
// "ceres"; null for any other name.
std::unique_ptr<opt::Solver> MakeSolver(const std::string& backend);
// The back-ends and, for each, the algorithm names it takes (what io::LoadProblem accepts).
std::vector<std::pair<std::string, std::vector<std::string>>> SolverCatalog();

}  // namespace tiltopt::solvers
