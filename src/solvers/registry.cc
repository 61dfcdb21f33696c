// The back-ends by name, for the command line and the Python module.
#include "tiltopt/solvers/solvers.h"

namespace tiltopt::solvers {

std::unique_ptr<opt::Solver> MakeSolver(const std::string& backend) {
  if (backend == "nlopt") return MakeNloptSolver();
  if (backend == "ipopt") return MakeIpoptSolver();
  if (backend == "ceres") return MakeCeresSolver();
  return nullptr;
}

std::vector<std::pair<std::string, std::vector<std::string>>> SolverCatalog() {
  std::vector<std::pair<std::string, std::vector<std::string>>> catalog;
  for (const char* backend : {"nlopt", "ipopt", "ceres"}) {
    if (const std::unique_ptr<opt::Solver> solver = MakeSolver(backend)) {
      catalog.emplace_back(backend, solver->algorithms());
    }
  }
  return catalog;
}

}  // namespace tiltopt::solvers
