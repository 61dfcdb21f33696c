// Pieces shared by the Python module's source files (python/src/*.cc).
#pragma once

#include <pybind11/pybind11.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/io/config_io.h"

namespace tiltopt::python {

namespace py = pybind11;

// tiltopt.Config: a whole configuration. Sections (cfg.gait, cfg.controller.attitude) are
// views into the same Config, so that cfg.gait.period = 1.5 changes cfg.
struct PyConfig {
  std::shared_ptr<Config> config;
};

// tiltopt.ConfigSection: the struct at `path` ("gait", "controller.attitude") of `root`.
struct PySection {
  std::shared_ptr<Config> root;
  std::string path;
};

// ---- config_py.cc

void BindConfig(py::module_& m);

// A config argument as the functions take it: None (the built-in defaults), a path (str or
// os.PathLike, loaded as the CLI loads CONFIG), a dict (as Config.from_dict) or a Config;
// then `set` (a list of "KEY=VALUE" or a dict {key: value}), applied in order as --set.
// The result is validated. Raises ValueError with the loader's message (the CLI's).
Config ResolveConfig(const py::object& config, const py::object& set);

// `set` as "KEY=VALUE" strings (a dict's values written as YAML).
std::vector<std::string> Overrides(const py::object& set);

// A Python value as YAML flow text the strict loader reads back exactly: None, bool, int,
// float (shortest round trip, .inf/.nan), str (double-quoted, so "0.5" stays a string),
// dict, list/tuple/1-D array, Config and ConfigSection (their dicts). TypeError otherwise.
std::string ToYaml(const py::handle& value);

// Every key of `config` as "KEY=VALUE": loading them over the defaults gives `config`.
std::vector<std::string> AsOverrides(const Config& config);

// The value at a dot path ("gait.period", "controller.attitude.k1[0]") as Python.
py::object ConfigValue(const Config& config, const std::string& path);

// `object` as a Python object: a new tiltopt.Config holding a copy.
py::object NewConfig(const Config& config);

// Raises ValueError with error.ToString().
[[noreturn]] void ThrowConfigError(const io::ConfigError& error);

// A path argument (str or os.PathLike) as a string; empty for None.
std::string PathArgument(const py::object& path);

// ---- interrupt.cc

// Runs long work with the GIL released, so that other Python threads run meanwhile, and
// honours Ctrl-C: the work runs on a worker thread while the calling thread, every 20 ms,
// takes the GIL and lets Python run its signal handlers (PyErr_CheckSignals). When one
// raises (KeyboardInterrupt for SIGINT), stop() turns true, the work is expected to wind
// down (solvers read it between evaluations), and the exception is kept for Reraise().
class Interruptible {
 public:
  // Runs work() to completion; rethrows what it throws.
  void Run(const std::function<void()>& work);
  const std::atomic<bool>& stop() const { return stop_; }
  bool interrupted() const { return static_cast<bool>(type_); }
  // Restores the kept exception, with attribute `name` = `value` when given, and throws it.
  [[noreturn]] void Reraise(const char* name = nullptr, const py::object& value = py::none());

 private:
  std::atomic<bool> stop_{false};
  py::object type_, value_, trace_;
};

// ---- commands_py.cc

void BindCommands(py::module_& m);

}  // namespace tiltopt::python
