#include "tiltopt/io/problem_io.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <type_traits>
#include <utility>

#include "yaml_archive.h"

namespace tiltopt::io {
namespace {

namespace fs = std::filesystem;
using internal::ClosestMatch;
using internal::Describe;
using internal::JoinPath;
using internal::JoinWords;
using internal::LineOf;
using internal::Origin;

constexpr char kOverrideSource[] = "--set";

// Keep in sync with problems/default.yaml: tests/io/problem_io_test.cc compares the two.
constexpr char kDefaultProblem[] =
    R"yaml(# The default problem of `tiltopt optimize` (run without PROBLEM): the attitude gains of the
# third-order PD (26), roll and pitch tied (yaw keeps its default), for the line reference
# with the continuous cat trot (T = 2 s) and the modified decoupler, minimizing the mean
# integrated squared position error over t in [10, 30] s on the nominal plant and 16
# plants with 5 % normal uncertainty on the plant's mass, inertia, thrust and drag
# coefficients and arm length (the controller keeps its nominal model: a real mismatch),
# each of which must keep every rotor 150 rad/s clear of zero, with every closed-loop pole
# damped at least 0.2 (without it the optima are attitude loops damped 0.1 that lose
# held-out plants) and no rotor asked for more than 5e4 rad/s^2 (without it Ipopt's optimum
# asks 2.1e5 in a start-up transient the 5 ms step does not resolve, and crashes under
# dopri5). It starts from the default gains (a triple attitude pole at -20); SLSQP with AD
# gradients. After the solve, both points fly 200 held-out plants and the integration
# check. See problems/README.md.
config:
  gait: {type: cat_trot_continuous, amplitude: 0.65, period: 2}
  controller: {decoupler: modified}
  reference: {type: line}
  sim: {duration: 30, settle_time: 10, integrator: rk4, step: 0.005}
scenarios:
  - name: line
parameters:
  # In a flow list, paths with an index must be quoted ([ ] are YAML's list brackets).
  - name: attitude_k1_rp
    paths: ["controller.attitude.k1[0]", "controller.attitude.k1[1]"]
    lower: 10
    upper: 300
    log: true
  - name: attitude_k2_rp
    paths: ["controller.attitude.k2[0]", "controller.attitude.k2[1]"]
    lower: 100
    upper: 20000
    log: true
  - name: attitude_k3_rp
    paths: ["controller.attitude.k3[0]", "controller.attitude.k3[1]"]
    lower: 500
    upper: 200000
    log: true
objective:
  - {metric: ise, weight: 1}
constraints:
  invertibility: {enabled: true, margin: 0.1}
  routh: {enabled: true, margin: 0.001}
  run_ok: {enabled: true, min_decoupling_margin: 0.05, rotor_speed_margin: 150}
  # Damping ratio of every axis' closed-loop poles; 0.2 is what the fixed axes allow (the
  # default altitude loop's pair is damped 0.202).
  poles: {min_damping: 0.2}
  # rad/s^2, on every plant: the default gains ask at most 1.7e4, SLSQP's optimum 1.4e4.
  metric_bounds: [{metric: max_rotor_acceleration, upper: 50000}]
uncertainty:
  samples: 16
  seed: 1
  aggregate: mean
  distributions:
    plant.mass: normal_rel:0.05
    plant.inertia[0]: normal_rel:0.05
    plant.inertia[1]: normal_rel:0.05
    plant.inertia[2]: normal_rel:0.05
    plant.thrust_coefficient: normal_rel:0.05
    plant.drag_coefficient: normal_rel:0.05
    plant.arm_length: normal_rel:0.05
verify: {samples: 200, seed: 2}
gradient: ad
solver:
  backend: nlopt
  algorithm: slsqp
  ftol_rel: 1e-6
  xtol_rel: 1e-6
  constraint_tol: 1e-5  # SLSQP ends within 3e-6 of the damping bound (dimensionless)
  max_evaluations: 100
  seed: 1
  multistart: 1
)yaml";

ConfigError MakeError(std::string file, int line, std::string key, std::string message) {
  return ConfigError{std::move(file), line, std::move(key), std::move(message)};
}

// Thrown inside the loader only; LoadProblemFromString turns it into the returned error.
struct LoadFailure {
  ConfigError error;
};

std::string Trim(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  const size_t end = s.find_last_not_of(" \t");
  return s.substr(begin, end - begin + 1);
}

bool StartsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

// True when `path` is `root` or lies below it ("a.b" under "a", "p[0].x" under "p[0]").
bool IsUnder(const std::string& path, const std::string& root) {
  return path == root || StartsWith(path, root + ".") || StartsWith(path, root + "[");
}

// Lookup without insertion (a non-const yaml-cpp operator[] would add the key).
YAML::Node ConstChild(const YAML::Node& map, const std::string& key) {
  if (map.IsMap()) {
    const YAML::Node& const_map = map;
    YAML::Node child = const_map[key];
    if (child.IsDefined()) return child;
  }
  return YAML::Node(YAML::NodeType::Undefined);
}

// A YAML value as one line of text, for a config override "KEY=<text>".
std::string EmitFlow(const YAML::Node& node) {
  YAML::Emitter out;
  out.SetNullFormat(YAML::LowerNull);
  out << YAML::Flow << node;
  return out.c_str();
}

// ---- --set on problem keys

// One component of an override key: a mapping key, optionally indexing the list under it.
struct Step {
  std::string key;
  std::optional<size_t> index;
};

// Splits "parameters[0].initial" into steps. Inside a scenario's `set` mapping the keys are
// themselves dot paths, so everything after "scenarios[i].set." is one key.
std::optional<std::string> ParseKey(const std::string& key, std::vector<Step>* steps) {
  std::vector<std::string> parts;
  std::stringstream in(key);
  for (std::string part; std::getline(in, part, '.');) parts.push_back(part);
  if (parts.empty() || key.back() == '.') return "empty component";
  for (size_t i = 0; i < parts.size(); ++i) {
    std::string part = parts[i];
    if (!steps->empty() && steps->back().key == "set" && steps->size() == 2 &&
        (*steps)[0].key == "scenarios" && (*steps)[0].index) {
      std::string rest = part;
      for (size_t j = i + 1; j < parts.size(); ++j) rest += "." + parts[j];
      steps->push_back({rest, std::nullopt});
      return std::nullopt;
    }
    Step step;
    const size_t bracket = part.find('[');
    if (bracket != std::string::npos) {
      const size_t close = part.find(']', bracket);
      if (close != part.size() - 1) return "an index [i] may only end a component";
      const std::string digits = part.substr(bracket + 1, close - bracket - 1);
      if (digits.empty() || digits.size() > 9 ||
          digits.find_first_not_of("0123456789") != std::string::npos) {
        return "index '" + internal::Shorten(digits) + "' is not a valid index";
      }
      step.index = std::stoul(digits);
      part = part.substr(0, bracket);
    }
    if (part.empty() || part.find_first_of(" \t[]") != std::string::npos) {
      return "empty or invalid component";
    }
    step.key = part;
    steps->push_back(step);
  }
  return std::nullopt;
}

// `node` with steps[i..] set to `value`, every mapping and list on the way rebuilt
// (internal::WithEntry: YAML aliases share nodes, and --set must change only the key it
// names). A missing mapping on the way is created and its path stored in *created when that
// is still empty; a list element must exist. *path gets the full path set.
YAML::Node WithSteps(const YAML::Node& node, const std::vector<Step>& steps, size_t i,
                     const YAML::Node& value, const std::string& key, std::string here,
                     std::string* path, std::string* created) {
  const Step& s = steps[i];
  const bool last = i + 1 == steps.size();
  here = JoinPath(here, s.key);
  if (last && !s.index) {
    *path = here;
    return internal::WithEntry(node, s.key, value);
  }
  YAML::Node child = ConstChild(node, s.key);
  if (s.index) {
    if (!child.IsSequence()) {
      throw LoadFailure{
          MakeError(kOverrideSource, 0, key,
                    "cannot index '" + here + "': it is " + Describe(child) + ", not a list")};
    }
    if (*s.index >= child.size()) {
      throw LoadFailure{MakeError(kOverrideSource, 0, key,
                                  "index " + std::to_string(*s.index) + " out of range: '" + here +
                                      "' has " + std::to_string(child.size()) + " elements")};
    }
    here += "[" + std::to_string(*s.index) + "]";
    if (last) {
      *path = here;
      return internal::WithEntry(node, s.key, internal::WithElement(child, *s.index, value));
    }
    const YAML::Node& list = child;
    YAML::Node element = list[*s.index];
    if (!element.IsMap()) {
      element.reset(YAML::Node(YAML::NodeType::Map));
      if (created->empty()) *created = here;
    }
    const YAML::Node rebuilt = WithSteps(element, steps, i + 1, value, key, here, path, created);
    return internal::WithEntry(node, s.key, internal::WithElement(child, *s.index, rebuilt));
  }
  if (!child.IsDefined() || !child.IsMap()) {
    child.reset(YAML::Node(YAML::NodeType::Map));
    if (created->empty()) *created = here;
  }
  return internal::WithEntry(node, s.key,
                             WithSteps(child, steps, i + 1, value, key, here, path, created));
}

// Applies one "KEY=VALUE" to the problem tree, creating mappings on the way (the override
// wins over the file); a list element must exist. Records the written subtree in *roots so
// that errors below it are reported as "--set".
void ApplyOverride(const std::string& text, YAML::Node* root, std::vector<std::string>* roots) {
  if (internal::FindInvalidUtf8(text) != std::string::npos) {
    throw LoadFailure{
        MakeError(kOverrideSource, 0, "", "invalid UTF-8 in an override: it must be UTF-8")};
  }
  const size_t eq = text.find('=');
  if (eq == std::string::npos) {
    throw LoadFailure{
        MakeError(kOverrideSource, 0, "",
                  "malformed override '" + internal::Shorten(text) + "': expected KEY=VALUE")};
  }
  const std::string key = Trim(text.substr(0, eq));
  std::vector<Step> steps;
  if (key.empty()) {
    throw LoadFailure{
        MakeError(kOverrideSource, 0, "",
                  "malformed override '" + internal::Shorten(text) + "': empty key before '='")};
  }
  if (std::optional<std::string> why = ParseKey(key, &steps)) {
    throw LoadFailure{MakeError(kOverrideSource, 0, key,
                                "malformed key: " + *why +
                                    " (expected a dot path like solver.max_evaluations or "
                                    "parameters[0].initial)")};
  }
  YAML::Node value;
  try {
    value.reset(YAML::Load(text.substr(eq + 1)));
  } catch (const YAML::Exception& e) {
    throw LoadFailure{
        MakeError(kOverrideSource, 0, key,
                  "invalid YAML value '" + internal::Shorten(text.substr(eq + 1)) + "': " + e.msg)};
  }

  std::string written_root, path;
  root->reset(WithSteps(*root, steps, 0, value, key, "", &path, &written_root));
  roots->push_back(written_root.empty() ? path : written_root);
}

// ---- the strict loader

// The entries of one mapping, checked against its valid keys.
struct Field {
  std::string name;
  YAML::Node key;
  YAML::Node value;
};

class Fields {
 public:
  explicit Fields(std::vector<Field> fields) : fields_(std::move(fields)) {}
  const Field* Find(const std::string& name) const {
    for (const Field& f : fields_) {
      if (f.name == name) return &f;
    }
    return nullptr;
  }

 private:
  std::vector<Field> fields_;
};

// Where a config override came from, to point a config error back at the problem file.
struct ConfigOverride {
  std::string text;  // "KEY=VALUE"
  std::string key;   // KEY
  Origin origin;
  std::string context;  // "config" or "scenario 'circle' set"
};

class ProblemLoader {
 public:
  ProblemLoader(std::string file, std::string base_dir, std::vector<std::string> override_roots,
                const SolverCatalog& catalog)
      : file_(std::move(file)),
        base_dir_(std::move(base_dir)),
        roots_(std::move(override_roots)),
        catalog_(catalog) {}

  void Load(const YAML::Node& root, OptimizationProblem* out);

 private:
  Origin OriginOf(const std::string& path, int line) const {
    for (const std::string& root : roots_) {
      if (IsUnder(path, root)) return {kOverrideSource, 0};
    }
    return {file_, line};
  }
  [[noreturn]] void Fail(const std::string& path, int line, const std::string& message) const {
    const Origin o = OriginOf(path, line);
    throw LoadFailure{MakeError(o.file, o.line, path, message)};
  }

  Fields Map(const YAML::Node& node, const std::string& path, int line,
             const std::vector<std::string>& valid) const;
  double Double(const Field& f, const std::string& path) const;
  int Int(const Field& f, const std::string& path) const;
  bool Bool(const Field& f, const std::string& path) const;
  std::string String(const Field& f, const std::string& path) const;
  std::string Choice(const Field& f, const std::string& path,
                     const std::vector<std::string>& choices, const std::string& what) const;
  const Field& Required(const Fields& fields, const std::string& name, const std::string& prefix,
                        int line) const {
    const Field* f = fields.Find(name);
    if (f == nullptr) Fail(prefix, line, "missing key '" + JoinPath(prefix, name) + "'");
    return *f;
  }

  void LoadConfigs(const Fields& top, OptimizationProblem* out);
  void LoadBase(const Field& f);
  opt::ScenarioSpec LoadScenario(const YAML::Node& node, size_t i, int list_line,
                                 const std::vector<ConfigOverride>& common) const;
  void LoadParameters(const Field& f, OptimizationProblem* out);
  std::vector<std::string> LoadParameterPaths(const Fields& p, const std::string& path, int line);
  void CheckRangeGivesValidConfigs(const Fields& p, const std::string& path,
                                   const opt::ParameterSpec& spec,
                                   const std::vector<opt::ScenarioSpec>& scenarios) const;
  void LoadParameterRange(const Fields& p, const std::string& path, int line,
                          opt::ParameterSpec* spec);
  void LoadObjective(const Field& f, OptimizationProblem* out);
  void LoadConstraints(const Field& f, OptimizationProblem* out);
  void LoadSolver(const Field* f, OptimizationProblem* out);
  // solver.NAME's value, as a V, refused below `minimum` (or at it, `strict`).
  template <class V>
  V SolverNumber(const Field& v, const char* name, int minimum, bool strict) const {
    const std::string key = std::string("solver.") + name;
    if constexpr (std::is_floating_point_v<V>) {
      const double x = Double(v, key);
      if (strict && !(x > minimum)) Fail(key, LineOf(v.key), "must be positive");
      if (!strict && !(x >= minimum)) Fail(key, LineOf(v.key), "must not be negative");
      return x;
    } else {
      const int x = Int(v, key);
      if (x < minimum) {
        Fail(key, LineOf(v.key),
             "must be at least " + std::to_string(minimum) + ", got " + std::to_string(x));
      }
      return static_cast<V>(x);
    }
  }
  void LoadRunHealth(const Field* f, opt::ConstraintSpec* c) const;
  void RefuseConstraintsForCeres(const Fields& top, const OptimizationProblem& out) const;
  void LoadPoles(const Field* f, opt::ConstraintSpec* c) const;
  void LoadPoleAxes(const Field& f, const std::string& path, opt::ConstraintSpec* c) const;
  void LoadUncertainty(const Field* f, const std::string& name, opt::UncertaintySpec* u) const;
  Config ResolveConfig(const std::vector<ConfigOverride>& overrides) const;

  std::string file_, base_dir_;
  std::string base_path_;  // resolved `base:`; empty: built-in defaults
  std::vector<std::string> roots_;
  const SolverCatalog& catalog_;
  Config base_config_;  // base + the config block, for default initial values
  std::vector<std::string> scenario_names_;
};

Fields ProblemLoader::Map(const YAML::Node& node, const std::string& path, int line,
                          const std::vector<std::string>& valid) const {
  if (!node.IsMap()) {
    Fail(path, LineOf(node) > 0 ? LineOf(node) : line,
         "expected a mapping with keys " + JoinWords(valid) + ", got " + Describe(node));
  }
  std::vector<Field> fields;
  for (YAML::const_iterator it = node.begin(); it != node.end(); ++it) {
    // Copies: it-> returns a proxy, and a reference into it would dangle.
    const YAML::Node key = it->first;
    const YAML::Node value = it->second;
    if (!key.IsScalar()) Fail(path, LineOf(key), "keys must be plain names, got " + Describe(key));
    const std::string& name = key.Scalar();
    const std::string key_path = JoinPath(path, name);
    if (std::find(valid.begin(), valid.end(), name) == valid.end()) {
      Fail(key_path, LineOf(key), internal::UnknownKeyMessage(path, name, valid));
    }
    for (const Field& seen : fields) {
      // yaml-cpp keeps duplicates and returns the first, so a second one would be ignored.
      if (seen.name == name) {
        Fail(key_path, LineOf(key),
             "duplicate key (first set on line " + std::to_string(LineOf(seen.key)) + ")");
      }
    }
    fields.push_back({name, key, value});
  }
  return Fields(std::move(fields));
}

double ProblemLoader::Double(const Field& f, const std::string& path) const {
  double v = 0.0;
  std::string why;
  if (!internal::ParseDouble(f.value, &v, &why) || !std::isfinite(v)) {
    Fail(path, LineOf(f.key), "expected a finite number, got " + Describe(f.value) + why);
  }
  return v;
}

int ProblemLoader::Int(const Field& f, const std::string& path) const {
  int v = 0;
  std::string why;
  if (!internal::ParseInt(f.value, &v, &why)) {
    Fail(path, LineOf(f.key), "expected an integer, got " + Describe(f.value) + why);
  }
  return v;
}

bool ProblemLoader::Bool(const Field& f, const std::string& path) const {
  bool v = false;
  if (!internal::ParseBool(f.value, &v)) {
    Fail(path, LineOf(f.key), "expected true or false, got " + Describe(f.value));
  }
  return v;
}

std::string ProblemLoader::String(const Field& f, const std::string& path) const {
  if (!f.value.IsScalar()) {
    Fail(path, LineOf(f.key), "expected a string, got " + Describe(f.value));
  }
  return f.value.Scalar();
}

std::string ProblemLoader::Choice(const Field& f, const std::string& path,
                                  const std::vector<std::string>& choices,
                                  const std::string& what) const {
  const std::string word = String(f, path);
  if (std::find(choices.begin(), choices.end(), word) == choices.end()) {
    std::string message =
        "unknown " + what + " '" + word + "'; expected one of " + JoinWords(choices);
    if (const std::string* close = ClosestMatch(word, choices)) {
      message += "; did you mean '" + *close + "'?";
    }
    Fail(path, LineOf(f.value) > 0 ? LineOf(f.value) : LineOf(f.key), message);
  }
  return word;
}

Config ProblemLoader::ResolveConfig(const std::vector<ConfigOverride>& overrides) const {
  std::vector<std::string> texts;
  for (const ConfigOverride& o : overrides) texts.push_back(o.text);
  Config config;
  ConfigError error;
  if (LoadConfig(base_path_, texts, &config, &error)) return config;
  if (error.file == kOverrideSource) {
    // The override is ours: point at the problem file's line that wrote it. The config
    // loader reports the key of the override or the offending key below it.
    for (auto it = overrides.rbegin(); it != overrides.rend(); ++it) {
      const std::string k = it->key.substr(0, it->key.find('['));
      if (error.key.empty() || IsUnder(error.key, k) || IsUnder(it->key, error.key)) {
        error.file = it->origin.file;
        error.line = it->origin.line;
        error.message = "in " + it->context + ": " + error.message;
        break;
      }
    }
  }
  throw LoadFailure{error};
}

// Flattens the `config:` block into "a.b.c=<yaml>" overrides, one per leaf. A null section
// (`vehicle:` with nothing under it) would reset the base's section to the defaults if
// passed on, while in a file it means "nothing to change", so it is skipped.
void FlattenConfig(const YAML::Node& node, const std::string& prefix,
                   const std::vector<std::string>& config_keys, const std::string& file,
                   std::vector<ConfigOverride>* out) {
  if (node.IsMap()) {
    for (YAML::const_iterator it = node.begin(); it != node.end(); ++it) {
      const std::string name = it->first.IsScalar() ? it->first.Scalar() : Describe(it->first);
      const std::string path = JoinPath(prefix, name);
      if (it->second.IsMap()) {
        FlattenConfig(it->second, path, config_keys, file, out);
        continue;
      }
      const bool section =
          std::any_of(config_keys.begin(), config_keys.end(),
                      [&](const std::string& k) { return StartsWith(k, path + "."); });
      if (it->second.IsNull() && section) continue;
      out->push_back(
          {path + "=" + EmitFlow(it->second), path, {file, LineOf(it->first)}, "config"});
    }
  }
}

void ProblemLoader::Load(const YAML::Node& root, OptimizationProblem* out) {
  const Fields top = Map(root, "", LineOf(root),
                         {"base", "config", "scenarios", "parameters", "objective", "constraints",
                          "uncertainty", "verify", "gradient", "solver"});
  LoadConfigs(top, out);
  const Field* parameters = top.Find("parameters");
  if (parameters == nullptr)
    Fail("parameters", 0, "missing key 'parameters' (the free parameters)");
  LoadParameters(*parameters, out);
  const Field* objective = top.Find("objective");
  if (objective == nullptr)
    Fail("objective", 0, "missing key 'objective' (a list of {metric, weight})");
  LoadObjective(*objective, out);
  if (const Field* f = top.Find("constraints")) LoadConstraints(*f, out);
  LoadUncertainty(top.Find("uncertainty"), "uncertainty", &out->spec.uncertainty);
  // Held-out plants: by default the optimization's distributions (or the plant defaults)
  // with another seed, so the verification never sees the plants the solver saw.
  out->verify.samples = 200;
  out->verify.seed = out->spec.uncertainty.seed + 1000003;
  LoadUncertainty(top.Find("verify"), "verify", &out->verify);
  if (out->verify.distributions.empty()) {
    out->verify.distributions = out->spec.uncertainty.distributions.empty()
                                    ? opt::DefaultPlantDistributions()
                                    : out->spec.uncertainty.distributions;
  }
  if (const Field* f = top.Find("gradient")) {
    out->spec.gradient = Choice(*f, "gradient", {"ad", "finite_difference"}, "gradient method");
  }
  LoadSolver(top.Find("solver"), out);

  // The problem layer's own checks (paths differentiable, metrics, ...): anything the
  // checks above let through is still reported against the problem file.
  const std::vector<std::string> issues = opt::ValidateProblemSpec(out->spec);
  for (const char* block : {"uncertainty", "constraints", "objective"}) {
    const Field* f = top.Find(block);
    if (!issues.empty() && StartsWith(issues.front(), block)) {
      Fail(block, f != nullptr ? LineOf(f->key) : 0, issues.front());
    }
  }
  if (issues.empty()) {
    // The held-out plants obey the same rules (keys known, not a free parameter, drawable).
    opt::ProblemSpec held_out = out->spec;
    held_out.uncertainty = out->verify;
    const std::vector<std::string> v = opt::ValidateProblemSpec(held_out);
    if (!v.empty()) {
      const Field* f = top.Find("verify");
      const std::string& why = v.front();
      Fail("verify", f != nullptr ? LineOf(f->key) : 0,
           StartsWith(why, "uncertainty") ? "verify" + why.substr(11) : why);
    }
  }
  if (issues.empty() && out->backend == "ceres") RefuseConstraintsForCeres(top, *out);
  if (!issues.empty()) {
    std::string key = "parameters";
    int line = parameters != nullptr ? LineOf(parameters->key) : 0;
    for (size_t i = 0; i < out->spec.parameters.size(); ++i) {
      const opt::ParameterSpec& p = out->spec.parameters[i];
      if (issues.front().find(p.name) != std::string::npos) {
        key = "parameters[" + std::to_string(i) + "]";
        line = out->parameter_lines[i];
        break;
      }
    }
    Fail(key, line, issues.front());
  }
}

void ProblemLoader::LoadConfigs(const Fields& top, OptimizationProblem* out) {
  if (const Field* f = top.Find("base")) LoadBase(*f);
  out->base = base_path_;

  std::vector<ConfigOverride> common;
  if (const Field* f = top.Find("config")) {
    if (!f->value.IsNull()) {
      if (!f->value.IsMap()) {
        Fail("config", LineOf(f->key),
             "expected a mapping of config sections, got " + Describe(f->value));
      }
      FlattenConfig(f->value, "", ConfigKeys(), file_, &common);
      for (ConfigOverride& o : common) o.origin = OriginOf("config." + o.key, o.origin.line);
    }
  }
  base_config_ = ResolveConfig(common);

  const Field* scenarios = top.Find("scenarios");
  if (scenarios == nullptr || scenarios->value.IsNull()) {
    out->spec.scenarios.push_back({"base", base_config_, 1.0});
    scenario_names_.push_back("base");
    return;
  }
  if (!scenarios->value.IsSequence() || scenarios->value.size() == 0) {
    Fail("scenarios", LineOf(scenarios->key),
         "expected a non-empty list of {name, weight, set}, got " + Describe(scenarios->value));
  }
  for (size_t i = 0; i < scenarios->value.size(); ++i) {
    opt::ScenarioSpec spec = LoadScenario(scenarios->value[i], i, LineOf(scenarios->key), common);
    scenario_names_.push_back(spec.name);
    out->spec.scenarios.push_back(std::move(spec));
  }
}

// `base:`, relative to the problem file's folder (to the working directory when given by
// --set): it must exist and be a readable regular file of bounded size. A directory, a
// device or a huge file is this file's error, at its `base:` line.
void ProblemLoader::LoadBase(const Field& f) {
  const std::string base = String(f, "base");
  fs::path p(base);
  if (p.is_relative() && OriginOf("base", 0).file != kOverrideSource) p = fs::path(base_dir_) / p;
  base_path_ = p.lexically_normal().string();
  std::error_code ec;
  if (!fs::exists(p, ec)) {
    Fail("base", LineOf(f.key), "base config '" + internal::Shorten(base_path_) + "' not found");
  }
  std::string why;
  if (!internal::CheckInputFile(base_path_, "base config '" + internal::Shorten(base_path_) + "'",
                                &why)) {
    Fail("base", LineOf(f.key), why);
  }
  if (fs::equivalent(p, file_, ec)) {  // else its `parameters:` read as unknown config keys
    Fail("base", LineOf(f.key),
         "base config '" + internal::Shorten(base_path_) +
             "' is this problem file; `base:` names a config file (vehicle:, gait:, ...)");
  }
}

// Scenario i: its name (a file name and a CSV/JSON key), weight, and config: the base with
// the common `config:` and then its own `set:` applied.
opt::ScenarioSpec ProblemLoader::LoadScenario(const YAML::Node& node, size_t i, int list_line,
                                              const std::vector<ConfigOverride>& common) const {
  const std::string path = "scenarios[" + std::to_string(i) + "]";
  const Fields s = Map(node, path, list_line, {"name", "weight", "set"});
  opt::ScenarioSpec spec;
  spec.name = "scenario" + std::to_string(i + 1);
  if (const Field* f = s.Find("name")) {
    spec.name = String(*f, path + ".name");
    if (spec.name.empty() ||
        spec.name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                    "0123456789_-") != std::string::npos) {
      Fail(path + ".name", LineOf(f->key),
           "scenario names may only use letters, digits, '_' and '-', got '" + spec.name + "'");
    }
    if (std::find(scenario_names_.begin(), scenario_names_.end(), spec.name) !=
        scenario_names_.end()) {
      Fail(path + ".name", LineOf(f->key), "duplicate scenario name '" + spec.name + "'");
    }
  }
  if (const Field* f = s.Find("weight")) {
    spec.weight = Double(*f, path + ".weight");
    if (spec.weight <= 0) Fail(path + ".weight", LineOf(f->key), "must be positive");
  }
  std::vector<ConfigOverride> overrides = common;
  if (const Field* f = s.Find("set")) {
    if (!f->value.IsNull() && !f->value.IsMap()) {
      Fail(
          path + ".set", LineOf(f->key),
          "expected a mapping of config dot paths to values (as --set), got " + Describe(f->value));
    }
    for (YAML::const_iterator it = f->value.begin(); f->value.IsMap() && it != f->value.end();
         ++it) {
      const std::string key = it->first.Scalar();
      const std::string set_path = path + ".set." + key;
      overrides.push_back({key + "=" + EmitFlow(it->second), key,
                           OriginOf(set_path, LineOf(it->first)),
                           "scenario '" + spec.name + "' set"});
    }
  }
  spec.config = ResolveConfig(overrides);
  return spec;
}

// Number of entries of the vector at the config dot path `bare`; 0 when it names none.
size_t VectorSize(const Config& config, const std::string& bare) {
  YAML::Node node = YAML::Load(ConfigToYaml(config));
  std::stringstream parts(bare);
  for (std::string part; std::getline(parts, part, '.');) {
    const YAML::Node child = ConstChild(node, part);
    if (!child.IsDefined()) return 0;
    node.reset(child);
  }
  return node.IsSequence() ? node.size() : 0;
}

// The config keys closest to a mistyped parameter path, for the "did you mean".
std::string PathSuggestion(const std::string& path) {
  const std::string bare = path.substr(0, path.find('['));
  const std::vector<std::string> keys = ConfigKeys();
  if (const std::string* close = ClosestMatch(bare, keys)) {
    if (*close != bare) return "; did you mean '" + *close + path.substr(bare.size()) + "'?";
  }
  return "";
}

// The config dot paths of one parameter (`path`, or `paths` for tied values), each a
// numeric config value.
std::vector<std::string> ProblemLoader::LoadParameterPaths(const Fields& p, const std::string& path,
                                                           int line) {
  std::vector<std::string> config_paths;
  const Field* one = p.Find("path");
  const Field* many = p.Find("paths");
  if (one != nullptr && many != nullptr) {
    Fail(path + ".paths", LineOf(many->key), "give either 'path' or 'paths', not both");
  }
  if (one == nullptr && many == nullptr) {
    Fail(path, line, "missing key '" + path + ".path' (or 'paths' for tied values)");
  }
  std::vector<std::pair<std::string, int>> paths;  // with their lines
  if (one != nullptr) {
    paths.emplace_back(String(*one, path + ".path"), LineOf(one->key));
  } else {
    if (!many->value.IsSequence() || many->value.size() == 0) {
      Fail(path + ".paths", LineOf(many->key),
           "expected a non-empty list of config dot paths, got " + Describe(many->value));
    }
    for (size_t k = 0; k < many->value.size(); ++k) {
      const YAML::Node item = many->value[k];
      if (!item.IsScalar()) {
        Fail(path + ".paths", LineOf(many->key),
             "expected a config dot path, got " + Describe(item));
      }
      paths.emplace_back(item.Scalar(), LineOf(item) > 0 ? LineOf(item) : LineOf(many->key));
    }
  }
  const std::string path_key = path + (one != nullptr ? ".path" : ".paths");
  for (const auto& [config_path, path_line] : paths) {
    Config probe = base_config_;
    if (!opt::SetConfigParameter(&probe, config_path, 1.0)) {
      const std::string bare = config_path.substr(0, config_path.find('['));
      if (const size_t n = VectorSize(base_config_, bare);
          n > 0 && bare.size() < config_path.size()) {
        Fail(path_key, path_line,
             "index out of range in '" + internal::Shorten(config_path) + "': '" + bare + "' has " +
                 std::to_string(n) + " entries (indices 0 to " + std::to_string(n - 1) + ")");
      }
      Fail(path_key, path_line,
           "unknown parameter path '" + internal::Shorten(config_path) +
               "' (not a numeric config value)" + PathSuggestion(config_path));
    }
    config_paths.push_back(config_path);
  }
  return config_paths;
}

// lower, upper, log and initial of one parameter (initial defaults to the base config's).
void ProblemLoader::LoadParameterRange(const Fields& p, const std::string& path, int line,
                                       opt::ParameterSpec* spec) {
  const Field& lower = Required(p, "lower", path, line);
  const Field& upper = Required(p, "upper", path, line);
  spec->lower = Double(lower, path + ".lower");
  spec->upper = Double(upper, path + ".upper");
  if (!(spec->lower < spec->upper)) {
    Fail(path + ".upper", LineOf(upper.key),
         "empty bounds: lower (" + internal::FormatDouble(spec->lower) + ") must be below upper (" +
             internal::FormatDouble(spec->upper) + ")");
  }
  if (const Field* l = p.Find("log")) spec->log_scale = Bool(*l, path + ".log");
  if (spec->log_scale && spec->lower <= 0) {
    Fail(path + ".lower", LineOf(lower.key),
         "log scaling needs a positive lower bound, got " + internal::FormatDouble(spec->lower));
  }
  const std::string range =
      "[" + internal::FormatDouble(spec->lower) + ", " + internal::FormatDouble(spec->upper) + "]";
  if (const Field* init = p.Find("initial")) {
    spec->initial = Double(*init, path + ".initial");
    if (spec->initial < spec->lower || spec->initial > spec->upper) {
      Fail(path + ".initial", LineOf(init->key),
           "initial value " + internal::FormatDouble(spec->initial) + " outside the bounds " +
               range);
    }
  } else {
    if (!ConfigParameterValue(base_config_, spec->paths.front(), &spec->initial)) {
      Fail(path + ".initial", line, "no initial value and none at '" + spec->paths.front() + "'");
    }
    if (spec->initial < spec->lower || spec->initial > spec->upper) {
      Fail(path + ".initial", line,
           "no initial value given, and the base config's value at '" + spec->paths.front() +
               "' (" + internal::FormatDouble(spec->initial) + ") lies outside the bounds " +
               range + "; give 'initial'");
    }
  }
}

// Every value the solver may try must make a flyable config (a mass of -0.375 would be
// simulated and written to best.yaml, which tiltopt itself then rejects): the bounds and the
// initial value, written into each scenario's config, pass the config's own checks. (The
// set between the bounds holds what they hold for every check that is a range or a sign.)
void ProblemLoader::CheckRangeGivesValidConfigs(
    const Fields& p, const std::string& path, const opt::ParameterSpec& spec,
    const std::vector<opt::ScenarioSpec>& scenarios) const {
  const struct {
    const char* key;
    double value;
  } ends[] = {{"lower", spec.lower}, {"upper", spec.upper}, {"initial", spec.initial}};
  for (const auto& end : ends) {
    for (const opt::ScenarioSpec& s : scenarios) {
      Config c = s.config;
      for (const std::string& target : spec.paths) opt::SetConfigParameter(&c, target, end.value);
      ConfigError why;
      if (ValidateConfig(c, &why)) continue;
      const Field* f = p.Find(end.key);
      Fail(path + "." + end.key, f != nullptr ? LineOf(f->key) : 0,
           "at " + std::string(end.key) + " = " + internal::FormatDouble(end.value) + " the " +
               (scenarios.size() > 1 ? "scenario '" + s.name + "' " : std::string()) +
               "config is invalid: key '" + why.key + "': " + why.message);
    }
  }
}

void ProblemLoader::LoadParameters(const Field& f, OptimizationProblem* out) {
  if (!f.value.IsSequence() || f.value.size() == 0) {
    Fail("parameters", LineOf(f.key),
         "expected a non-empty list of parameters {name, path | paths, lower, upper, initial, "
         "log}, got " +
             Describe(f.value));
  }
  std::vector<std::string> names;
  for (size_t i = 0; i < f.value.size(); ++i) {
    const YAML::Node node = f.value[i];
    const std::string path = "parameters[" + std::to_string(i) + "]";
    const int line = LineOf(node) > 0 ? LineOf(node) : LineOf(f.key);
    const Fields p =
        Map(node, path, line, {"name", "path", "paths", "lower", "upper", "initial", "log"});
    opt::ParameterSpec spec;
    spec.paths = LoadParameterPaths(p, path, line);
    spec.name = spec.paths.front();
    if (const Field* n = p.Find("name")) spec.name = String(*n, path + ".name");
    if (std::find(names.begin(), names.end(), spec.name) != names.end()) {
      Fail(path + ".name", line, "duplicate parameter name '" + spec.name + "'");
    }
    names.push_back(spec.name);

    LoadParameterRange(p, path, line, &spec);
    CheckRangeGivesValidConfigs(p, path, spec, out->spec.scenarios);
    out->parameter_lines.push_back(OriginOf(path, line).line);
    out->spec.parameters.push_back(std::move(spec));
  }
}

void ProblemLoader::LoadObjective(const Field& f, OptimizationProblem* out) {
  if (!f.value.IsSequence() || f.value.size() == 0) {
    Fail("objective", LineOf(f.key),
         "expected a non-empty list of {metric, weight}, got " + Describe(f.value));
  }
  const std::vector<std::string> metrics = opt::ProblemMetricNames();
  for (size_t i = 0; i < f.value.size(); ++i) {
    const std::string path = "objective[" + std::to_string(i) + "]";
    const YAML::Node node = f.value[i];
    const int line = LineOf(node) > 0 ? LineOf(node) : LineOf(f.key);
    const Fields t = Map(node, path, line, {"metric", "weight"});
    opt::ObjectiveTerm term;
    term.metric = Choice(Required(t, "metric", path, line), path + ".metric", metrics, "metric");
    if (const Field* w = t.Find("weight")) term.weight = Double(*w, path + ".weight");
    out->objective_lines.push_back(OriginOf(path, line).line);
    out->spec.objective.push_back(term);
  }
}

void ProblemLoader::LoadConstraints(const Field& f, OptimizationProblem* out) {
  if (f.value.IsNull()) return;
  opt::ConstraintSpec& c = out->spec.constraints;
  const Fields fields = Map(f.value, "constraints", LineOf(f.key),
                            {"invertibility", "routh", "run_ok", "poles", "max_rotor_speed",
                             "max_tilt_rate", "metric_bounds"});
  // One built-in: `true`/`false`, or {enabled, <margin key>}.
  const auto builtin = [&](const char* name, const char* margin_key, bool* enabled,
                           double* margin) {
    const Field* b = fields.Find(name);
    if (b == nullptr) return;
    const std::string path = std::string("constraints.") + name;
    bool flag = false;
    if (internal::ParseBool(b->value, &flag)) {
      *enabled = flag;
      return;
    }
    const Fields sub = Map(b->value, path, LineOf(b->key), {"enabled", margin_key});
    if (const Field* e = sub.Find("enabled")) *enabled = Bool(*e, path + ".enabled");
    if (const Field* m = sub.Find(margin_key)) {
      *margin = Double(*m, JoinPath(path, margin_key));
      if (*margin < 0) Fail(JoinPath(path, margin_key), LineOf(m->key), "must not be negative");
    }
  };
  builtin("invertibility", "margin", &c.invertibility, &c.invertibility_margin);
  builtin("routh", "margin", &c.routh, &c.routh_margin);
  LoadRunHealth(fields.Find("run_ok"), &c);
  LoadPoles(fields.Find("poles"), &c);
  const auto optional_positive = [&](const char* name, std::optional<double>* value) {
    const Field* v = fields.Find(name);
    if (v == nullptr || v->value.IsNull()) return;
    const std::string path = std::string("constraints.") + name;
    *value = Double(*v, path);
    if (**value <= 0) Fail(path, LineOf(v->key), "must be positive (rad/s)");
  };
  optional_positive("max_rotor_speed", &c.max_rotor_speed);
  optional_positive("max_tilt_rate", &c.max_tilt_rate);
  if (const Field* b = fields.Find("metric_bounds"); b != nullptr && !b->value.IsNull()) {
    if (!b->value.IsSequence()) {
      Fail("constraints.metric_bounds", LineOf(b->key),
           "expected a list of {metric, scenario, upper}, got " + Describe(b->value));
    }
    const std::vector<std::string> metrics = opt::ProblemMetricNames();
    for (size_t i = 0; i < b->value.size(); ++i) {
      const std::string path = "constraints.metric_bounds[" + std::to_string(i) + "]";
      const YAML::Node node = b->value[i];
      const int line = LineOf(node) > 0 ? LineOf(node) : LineOf(b->key);
      const Fields m = Map(node, path, line, {"metric", "scenario", "upper"});
      opt::MetricBound bound;
      bound.metric = Choice(Required(m, "metric", path, line), path + ".metric", metrics, "metric");
      if (const Field* s = m.Find("scenario")) {
        bound.scenario = Choice(*s, path + ".scenario", scenario_names_, "scenario");
      }
      bound.upper = Double(Required(m, "upper", path, line), path + ".upper");
      c.metric_bounds.push_back(bound);
    }
  }
}

// Ceres solves bound-constrained least squares on the nominal plant's tracking error: it
// would end wherever the constraints and the sampled plants say it must not.
void ProblemLoader::RefuseConstraintsForCeres(const Fields& top,
                                              const OptimizationProblem& out) const {
  const opt::TiltrotorProblem problem(out.spec);
  std::string why;
  if (problem.num_constraints() > 0) {
    const opt::ConstraintSpec& c = out.spec.constraints;
    std::string kinds;
    const auto add = [&](bool on, const char* name) {
      if (on) kinds += (kinds.empty() ? "" : ", ") + std::string(name);
    };
    add(c.invertibility, "invertibility");
    add(c.routh, "routh");
    add(c.run_ok, "run_ok");
    add(c.max_real_part || c.min_damping, "poles");
    add(c.max_rotor_speed.has_value(), "max_rotor_speed");
    add(c.max_tilt_rate.has_value(), "max_tilt_rate");
    add(!c.metric_bounds.empty(), "metric_bounds");
    why = "the problem has " + std::to_string(problem.num_constraints()) + " constraint rows (" +
          kinds +
          "); disable them (e.g. constraints: {invertibility: false, routh: false, "
          "run_ok: false}) or use ipopt or nlopt";
  } else if (out.spec.uncertainty.samples > 0) {
    why =
        "its residuals are the nominal plant's tracking errors; set uncertainty.samples: 0 "
        "or use ipopt or nlopt";
  }
  if (why.empty()) return;
  const Field* solver = top.Find("solver");
  Fail(
      "solver.backend", solver != nullptr ? LineOf(solver->key) : 0,
      "ceres solves least squares with bounds only and would ignore what it cannot honour: " + why);
}

void ProblemLoader::LoadRunHealth(const Field* f, opt::ConstraintSpec* c) const {
  if (f == nullptr) return;
  const std::string path = "constraints.run_ok";
  bool flag = false;
  if (internal::ParseBool(f->value, &flag)) {
    c->run_ok = flag;
    return;
  }
  const Fields sub =
      Map(f->value, path, LineOf(f->key),
          {"enabled", "min_decoupling_margin", "rotor_speed_margin", "smoothing", "max_attitude"});
  if (const Field* e = sub.Find("enabled")) c->run_ok = Bool(*e, path + ".enabled");
  const auto number = [&](const char* name, double* value, bool positive) {
    const Field* m = sub.Find(name);
    if (m == nullptr) return;
    *value = Double(*m, JoinPath(path, name));
    if (positive ? !(*value > 0) : *value < 0) {
      Fail(JoinPath(path, name), LineOf(m->key),
           positive ? "must be positive" : "must not be negative");
    }
  };
  number("min_decoupling_margin", &c->min_decoupling_margin, false);
  number("rotor_speed_margin", &c->rotor_speed_margin, false);
  number("smoothing", &c->smoothing, true);
  if (const Field* m = sub.Find("max_attitude")) {
    c->max_attitude = Double(*m, JoinPath(path, "max_attitude"));
    if (!(*c->max_attitude > 0 && *c->max_attitude < opt::ConstraintSpec::kMaxAttitudeLimit)) {
      Fail(JoinPath(path, "max_attitude"), LineOf(m->key), "must satisfy 0 < value < pi/2 [rad]");
    }
  }
}

void ProblemLoader::LoadPoles(const Field* f, opt::ConstraintSpec* c) const {
  if (f == nullptr || f->value.IsNull()) return;
  const std::string path = "constraints.poles";
  const Fields sub = Map(f->value, path, LineOf(f->key), {"max_real_part", "min_damping", "axes"});
  if (const Field* m = sub.Find("max_real_part")) {
    c->max_real_part = Double(*m, path + ".max_real_part");
  }
  if (const Field* m = sub.Find("min_damping")) {
    c->min_damping = Double(*m, path + ".min_damping");
    if (!(*c->min_damping >= 0 && *c->min_damping <= 1)) {
      Fail(path + ".min_damping", LineOf(m->key), "must lie in [0, 1]");
    }
  }
  if (const Field* m = sub.Find("axes")) LoadPoleAxes(*m, path + ".axes", c);
}

// constraints.poles.axes: a non-empty list of distinct axis names (opt::kStabilityAxes),
// each checked at its own line.
void ProblemLoader::LoadPoleAxes(const Field& f, const std::string& path,
                                 opt::ConstraintSpec* c) const {
  if (!f.value.IsSequence() || f.value.size() == 0) {
    Fail(path, LineOf(f.key),
         "expected a non-empty list of axes (roll, pitch, yaw, altitude, x, y), got " +
             Describe(f.value));
  }
  for (size_t k = 0; k < f.value.size(); ++k) {
    const YAML::Node item = f.value[k];
    const int line = LineOf(item) > 0 ? LineOf(item) : LineOf(f.key);
    const std::string axis = item.IsScalar() ? item.Scalar() : "";
    if (std::find(std::begin(opt::kStabilityAxes), std::end(opt::kStabilityAxes), axis) ==
        std::end(opt::kStabilityAxes)) {
      Fail(path, line, "expected one of roll, pitch, yaw, altitude, x, y, got " + Describe(item));
    }
    if (std::find(c->pole_axes.begin(), c->pole_axes.end(), axis) != c->pole_axes.end()) {
      Fail(path, line, "axis '" + axis + "' is listed twice");
    }
    c->pole_axes.push_back(axis);
  }
}

void ProblemLoader::LoadUncertainty(const Field* f, const std::string& name,
                                    opt::UncertaintySpec* u) const {
  if (f == nullptr || f->value.IsNull()) return;
  std::vector<std::string> keys = {"samples", "seed", "distributions"};
  if (name == "uncertainty") keys.push_back("aggregate");
  const Fields sub = Map(f->value, name, LineOf(f->key), keys);
  if (const Field* n = sub.Find("samples")) {
    u->samples = Int(*n, name + ".samples");
    if (u->samples < 0) Fail(name + ".samples", LineOf(n->key), "must not be negative");
    const int most = name == "verify" ? opt::UncertaintySpec::kMaxVerifySamples
                                      : opt::UncertaintySpec::kMaxSamples;
    if (u->samples > most) {
      Fail(name + ".samples", LineOf(n->key),
           "at most " + std::to_string(most) + ", got " + std::to_string(u->samples));
    }
  }
  if (const Field* n = sub.Find("seed")) {
    const int seed = Int(*n, name + ".seed");
    if (seed < 0) Fail(name + ".seed", LineOf(n->key), "must not be negative");
    u->seed = static_cast<uint64_t>(seed);
  }
  if (const Field* a = sub.Find("aggregate")) {
    std::string why;
    if (!opt::ParseAggregate(String(*a, name + ".aggregate"), &u->aggregate, &why)) {
      Fail(name + ".aggregate", LineOf(a->key), why);
    }
  }
  const Field* d = sub.Find("distributions");
  if (d == nullptr || d->value.IsNull()) return;
  const std::string dpath = name + ".distributions";
  if (!d->value.IsMap()) {
    Fail(dpath, LineOf(d->key),
         "expected a mapping of config dot paths to SPEC (normal:MEAN:SD, uniform:LO:HI, "
         "normal_rel:SD_FRACTION), got " +
             Describe(d->value));
  }
  u->distributions.clear();
  for (YAML::const_iterator it = d->value.begin(); it != d->value.end(); ++it) {
    const YAML::Node key = it->first;
    const YAML::Node value = it->second;
    const std::string key_path = JoinPath(dpath, key.Scalar());
    if (!value.IsScalar()) Fail(key_path, LineOf(key), "expected a SPEC, got " + Describe(value));
    double nominal = 0.0;
    if (!opt::ConfigParameter(base_config_, key.Scalar(), &nominal)) {
      Fail(key_path, LineOf(key),
           "unknown key '" + key.Scalar() + "' (not a numeric config value)" +
               PathSuggestion(key.Scalar()));
    }
    opt::Distribution dist;
    std::string why;
    if (!opt::ParseDistributionSpec(key.Scalar(), value.Scalar(), &dist, &why)) {
      Fail(key_path, LineOf(key), why);
    }
    u->distributions.push_back(dist);
  }
}

void ProblemLoader::LoadSolver(const Field* f, OptimizationProblem* out) {
  std::vector<std::string> backends;
  for (const auto& [name, algorithms] : catalog_) backends.push_back(name);
  out->backend = "nlopt";
  if (f == nullptr || f->value.IsNull()) {
    if (std::find(backends.begin(), backends.end(), out->backend) == backends.end()) {
      Fail("solver.backend", 0, "back-end 'nlopt' is not available");
    }
    out->solver.algorithm = DefaultAlgorithm(out->backend, catalog_);
    return;
  }
  opt::SolverOptions& o = out->solver;
  std::vector<std::string> keys = {"backend", "algorithm", "local_algorithm", "multistart"};
  opt::VisitNumericSolverOptions(&o,
                                 [&](const char* name, auto*, int, bool) { keys.push_back(name); });
  const Fields s = Map(f->value, "solver", LineOf(f->key), keys);
  if (const Field* b = s.Find("backend")) {
    out->backend = Choice(*b, "solver.backend", backends, "solver back-end");
  } else if (std::find(backends.begin(), backends.end(), out->backend) == backends.end()) {
    Fail("solver.backend", LineOf(f->key), "back-end 'nlopt' is not available");
  }
  std::vector<std::string> algorithms;
  for (const auto& [name, list] : catalog_) {
    if (name == out->backend) algorithms = list;
  }
  o.algorithm = DefaultAlgorithm(out->backend, catalog_);
  const std::string what = out->backend + " algorithm";
  if (const Field* a = s.Find("algorithm"))
    o.algorithm = Choice(*a, "solver.algorithm", algorithms, what);
  if (const Field* a = s.Find("local_algorithm")) {
    o.local_algorithm = Choice(*a, "solver.local_algorithm", algorithms, what);
  }
  opt::VisitNumericSolverOptions(&o, [&](const char* name, auto* value, int minimum, bool strict) {
    if (const Field* v = s.Find(name))
      *value = SolverNumber<std::remove_pointer_t<decltype(value)>>(*v, name, minimum, strict);
  });
  if (const Field* v = s.Find("multistart")) {
    out->multistart = SolverNumber<int>(*v, "multistart", 1, false);
    if (out->multistart > OptimizationProblem::kMaxStarts) {
      Fail("solver.multistart", LineOf(v->key),
           "at most " + std::to_string(OptimizationProblem::kMaxStarts) + ", got " +
               std::to_string(out->multistart));
    }
  }
}

std::optional<ConfigError> Load(const std::string& yaml, const std::string& source_name,
                                const std::string& base_dir,
                                const std::vector<std::string>& overrides,
                                const SolverCatalog& catalog, OptimizationProblem* out) {
  YAML::Node root;
  int parse_line = 0;
  std::string parse_message;
  if (!internal::ParseSingleDocument(yaml, &root, &parse_line, &parse_message)) {
    return MakeError(source_name, parse_line, "", parse_message);
  }
  if (!root.IsDefined() || root.IsNull()) root.reset(YAML::Node(YAML::NodeType::Map));
  if (!root.IsMap()) {
    return MakeError(source_name, LineOf(root), "",
                     "expected a mapping (base, config, scenarios, parameters, objective, "
                     "constraints, gradient, solver), got " +
                         Describe(root));
  }
  // Before any --set: a duplicate in the file is the file's error, at its line.
  if (internal::DuplicateKey d; internal::FindDuplicateKey(root, &d)) {
    return MakeError(source_name, d.line, d.path,
                     "duplicate key (first set on line " + std::to_string(d.first_line) + ")");
  }
  std::vector<std::string> roots;
  try {
    bool backend_set = false, algorithm_set = false;
    for (const std::string& text : overrides) {
      ApplyOverride(text, &root, &roots);
      const std::string key = Trim(text.substr(0, text.find('=')));
      backend_set = backend_set || key == "solver.backend" || key == "solver";
      algorithm_set = algorithm_set || key == "solver.algorithm" || key == "solver";
    }
    // Algorithm names belong to one back-end: switching back-ends from the command line
    // (--set solver.backend=ipopt) drops the file's algorithm for the new back-end's default
    // unless the algorithm is given too.
    if (backend_set && !algorithm_set) {
      YAML::Node solver = ConstChild(root, "solver");
      if (solver.IsMap()) {
        solver.remove("algorithm");
        solver.remove("local_algorithm");
      }
    }
    ProblemLoader loader(source_name, base_dir, roots, catalog);
    OptimizationProblem loaded;
    loaded.source = source_name;
    loader.Load(root, &loaded);
    *out = std::move(loaded);
  } catch (const LoadFailure& f) {
    return f.error;
  }
  return std::nullopt;
}

}  // namespace

const char* DefaultProblemYaml() { return kDefaultProblem; }

std::string DefaultAlgorithm(const std::string& backend, const SolverCatalog& catalog) {
  const char* preferred = backend == "nlopt"   ? "cobyla"
                          : backend == "ipopt" ? "ipopt"
                          : backend == "ceres" ? "levenberg_marquardt"
                                               : "";
  for (const auto& [name, algorithms] : catalog) {
    if (name != backend) continue;
    if (std::find(algorithms.begin(), algorithms.end(), preferred) != algorithms.end()) {
      return preferred;
    }
    return algorithms.empty() ? "" : algorithms.front();
  }
  return preferred;
}

bool LoadProblem(const std::string& path, const std::vector<std::string>& overrides,
                 const SolverCatalog& catalog, OptimizationProblem* problem, ConfigError* error) {
  if (path.empty()) {
    return LoadProblemFromString(kDefaultProblem, kDefaultProblemSource, "", overrides, catalog,
                                 problem, error);
  }
  std::string text, message;
  if (!ReadInputFile(path, "problem", &text, &message)) {
    *error = MakeError(path, 0, "", message);
    return false;
  }
  return LoadProblemFromString(text, path, fs::path(path).parent_path().string(), overrides,
                               catalog, problem, error);
}

bool LoadProblemFromString(const std::string& yaml, const std::string& source_name,
                           const std::string& base_dir, const std::vector<std::string>& overrides,
                           const SolverCatalog& catalog, OptimizationProblem* problem,
                           ConfigError* error) {
  std::optional<ConfigError> failure;
  try {
    failure = Load(yaml, source_name, base_dir, overrides, catalog, problem);
  } catch (const YAML::Exception& e) {
    // Not expected (node types are checked before use); a yaml-cpp surprise is an input
    // error, not a crash.
    failure = MakeError(source_name, e.mark.is_null() ? 0 : e.mark.line + 1, "",
                        std::string("YAML error: ") + e.msg);
  }
  if (failure) {
    *error = *failure;
    return false;
  }
  return true;
}

bool ConfigParameterValue(const Config& config, const std::string& path, double* value) {
  // Read back through the YAML writer: the config structs have no getter by path, and the
  // writer visits exactly the keys the loader (and SetConfigParameter) know.
  const YAML::Node root = YAML::Load(ConfigToYaml(config));
  std::string bare = path;
  std::optional<size_t> index;
  const size_t bracket = path.find('[');
  if (bracket != std::string::npos) {
    const size_t close = path.find(']', bracket);
    if (close != path.size() - 1) return false;
    const std::string digits = path.substr(bracket + 1, close - bracket - 1);
    if (digits.empty() || digits.size() > 9 ||
        digits.find_first_not_of("0123456789") != std::string::npos) {
      return false;
    }
    index = std::stoul(digits);
    bare = path.substr(0, bracket);
  }
  YAML::Node node = root;
  std::stringstream parts(bare);
  for (std::string part; std::getline(parts, part, '.');) {
    YAML::Node child = ConstChild(node, part);
    if (!child.IsDefined()) return false;
    node.reset(child);
  }
  if (node.IsSequence()) {
    const size_t i = index.value_or(0);
    if (i >= node.size()) return false;
    const YAML::Node element = node[i];
    node.reset(element);
  } else if (index) {
    return false;
  }
  std::string why;
  return internal::ParseDouble(node, value, &why);
}

}  // namespace tiltopt::io
