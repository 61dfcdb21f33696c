// The Python module `tiltopt` (pybind11): tilt-rotor simulation, conditions, sweeps,
// optimization and sensitivity from Python, on the same library functions as the CLI.
#include "bindings.h"
#include "tiltopt/io/results.h"

PYBIND11_MODULE(tiltopt, m) {
  m.doc() =
      "tiltopt: gait and gain design of an over-actuated tilt-rotor (Shen, Ma, Tsuchiya).\n\n"
      "    import tiltopt\n"
      "    cfg = tiltopt.load_config('configs/paper/line_fixed_modified.yaml')\n"
      "    cfg.gait.type = 'cat_trot_continuous'\n"
      "    r = tiltopt.simulate(cfg)\n"
      "    r.status, r.summary['sup_error'], r.trajectory['e_X']\n\n"
      "Functions: load_config, simulate, check, sweep, optimize, sensitivity; classes: "
      "Config, ConfigSection, SimulationResult, OptimizeResult. Bad input raises ValueError "
      "with the command line's message; a diverged run is a status. Long calls release the "
      "GIL and stop on Ctrl-C (KeyboardInterrupt).";
  m.attr("__version__") = tiltopt::io::TiltoptVersion();
  tiltopt::python::BindConfig(m);
  tiltopt::python::BindCommands(m);
}
