// tiltopt.Config and tiltopt.ConfigSection: attribute access to tiltopt::Config, derived
// from the config structs' Serialize() methods (the one key list, tiltopt/core/config.h)
// by the archives below. Values are set through io::SetConfigValues, so every assignment is
// checked by the same strict loader as a --set (types, choices, unknown keys with the
// closest key suggested); impossible values (Validate) are caught when the config is used.
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>

#include "bindings.h"

namespace tiltopt::python {
namespace {

std::vector<std::string> SplitPath(const std::string& path) {
  std::vector<std::string> parts;
  std::stringstream s(path);
  std::string part;
  while (std::getline(s, part, '.')) parts.push_back(part);
  return parts;
}

std::string Join(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

// Walks Serialize() down `path` and hands what it names to `op`: op.Leaf(value, choices)
// (choices null unless a VisitChoice) or op.Struct(sub). found() is false when the path
// names nothing.
template <typename Op>
class PathVisitor {
 public:
  PathVisitor(const std::vector<std::string>& path, size_t depth, Op* op)
      : path_(path), depth_(depth), op_(op) {}

  template <typename T>
  void Visit(const char* name, T* value, const char* /*doc*/) {
    if (Here(name) && Last()) {
      found_ = true;
      op_->Leaf(value, nullptr);
    }
  }
  void VisitChoice(const char* name, std::string* value, const std::vector<std::string>& choices,
                   const char* /*doc*/) {
    if (Here(name) && Last()) {
      found_ = true;
      op_->Leaf(value, &choices);
    }
  }
  template <typename S>
  void VisitStruct(const char* name, S* sub) {
    if (!Here(name)) return;
    if (Last()) {
      found_ = true;
      op_->Struct(sub);
      return;
    }
    PathVisitor inner(path_, depth_ + 1, op_);
    sub->Serialize(&inner);
    found_ = inner.found_;
  }

  bool found() const { return found_; }

 private:
  bool Here(const char* name) const { return depth_ < path_.size() && path_[depth_] == name; }
  bool Last() const { return depth_ + 1 == path_.size(); }

  const std::vector<std::string>& path_;
  size_t depth_;
  Op* op_;
  bool found_ = false;
};

// Runs `op` on what `path` names in *config (the whole config for an empty path).
template <typename Op>
bool VisitPath(Config* config, const std::string& path, Op* op) {
  if (path.empty()) {
    op->Struct(config);
    return true;
  }
  const std::vector<std::string> parts = SplitPath(path);
  PathVisitor<Op> visitor(parts, 0, op);
  config->Serialize(&visitor);
  return visitor.found();
}

// A plain value as Python. Vectors: `owner` set gives a writable numpy view into the config
// (kept alive by `owner`), so cfg.controller.attitude.k1[0] = 50 changes the config; null
// gives a list (for dicts).
py::object LeafToPython(double* v, const py::handle&) { return py::float_(*v); }
// (No key is an int today; the archive protocol allows them.)
[[maybe_unused]] py::object LeafToPython(int* v, const py::handle&) { return py::int_(*v); }
py::object LeafToPython(bool* v, const py::handle&) { return py::bool_(*v); }
py::object LeafToPython(std::string* v, const py::handle&) { return py::str(*v); }
// An optional number (a plant key that follows the vehicle while unset): None when unset.
py::object LeafToPython(std::optional<double>* v, const py::handle&) {
  return v->has_value() ? py::object(py::float_(**v)) : py::object(py::none());
}
template <int N, int O, int R, int C>
py::object LeafToPython(Eigen::Matrix<double, N, 1, O, R, C>* v, const py::handle& owner) {
  if (!owner) {
    py::list list;
    for (int i = 0; i < N; ++i) list.append((*v)[i]);
    return list;
  }
  return py::array_t<double>({N}, {static_cast<py::ssize_t>(sizeof(double))}, v->data(), owner);
}
// An optional vector is a copy (None when unset), read-only so that writing an element
// into it fails loudly instead of changing nothing; assign the whole vector instead.
template <int N, int O, int R, int C>
py::object LeafToPython(std::optional<Eigen::Matrix<double, N, 1, O, R, C>>* v,
                        const py::handle& owner) {
  if (!v->has_value()) return py::none();
  Eigen::Matrix<double, N, 1, O, R, C> copy = **v;
  if (!owner) return LeafToPython(&copy, owner);
  py::array_t<double> array(N, copy.data());
  array.attr("flags").attr("writeable") = false;
  return std::move(array);
}

// Every key of one struct (sub-structs as nested dicts) as a Python dict of plain values.
class DictWriter {
 public:
  template <typename T>
  void Visit(const char* name, T* value, const char* /*doc*/) {
    dict_[name] = LeafToPython(value, py::handle());
  }
  void VisitChoice(const char* name, std::string* value, const std::vector<std::string>&,
                   const char* doc) {
    Visit(name, value, doc);
  }
  template <typename S>
  void VisitStruct(const char* name, S* sub) {
    DictWriter inner;
    sub->Serialize(&inner);
    dict_[name] = inner.dict_;
  }
  py::dict dict() const { return dict_; }

 private:
  py::dict dict_;
};

// The names, docs and kinds of the keys of one struct, or (recursive) of every leaf.
struct KeyInfo {
  std::string path, doc;
  bool is_struct = false;
  std::vector<std::string> choices;
};
class KeyInfoLister {
 public:
  KeyInfoLister(std::string prefix, bool recursive)
      : prefix_(std::move(prefix)), recursive_(recursive) {}
  template <typename T>
  void Visit(const char* name, T* /*value*/, const char* doc) {
    keys_.push_back({Join(prefix_, name), doc, false, {}});
  }
  void VisitChoice(const char* name, std::string* /*value*/,
                   const std::vector<std::string>& choices, const char* doc) {
    keys_.push_back({Join(prefix_, name), doc, false, choices});
  }
  template <typename S>
  void VisitStruct(const char* name, S* sub) {
    if (!recursive_) {
      keys_.push_back({Join(prefix_, name), "", true, {}});
      return;
    }
    KeyInfoLister inner(Join(prefix_, name), true);
    sub->Serialize(&inner);
    keys_.insert(keys_.end(), inner.keys_.begin(), inner.keys_.end());
  }
  std::vector<KeyInfo> keys_;

 private:
  std::string prefix_;
  bool recursive_;
};

// Ops for VisitPath.
struct GetOp {
  std::shared_ptr<Config> root;
  std::string path;
  py::handle owner;  // the numpy views' base; null: plain copies
  py::object result;
  template <typename T>
  void Leaf(T* value, const std::vector<std::string>* /*choices*/) {
    result = LeafToPython(value, owner);
  }
  template <typename S>
  void Struct(S* /*sub*/) {
    result = py::cast(PySection{root, path});
  }
};
struct DictOp {
  py::object result;
  template <typename T>
  void Leaf(T* value, const std::vector<std::string>*) {
    result = LeafToPython(value, py::handle());
  }
  template <typename S>
  void Struct(S* sub) {
    DictWriter writer;
    sub->Serialize(&writer);
    result = writer.dict();
  }
};
struct KeysOp {
  std::string prefix;
  std::vector<KeyInfo> keys;
  template <typename T>
  void Leaf(T*, const std::vector<std::string>*) {}
  template <typename S>
  void Struct(S* sub) {
    KeyInfoLister lister(prefix, false);
    sub->Serialize(&lister);
    keys = lister.keys_;
  }
};

// A capsule owning a reference to `root`: the base of numpy views into it.
py::object Owner(const std::shared_ptr<Config>& root) {
  auto* keep = new std::shared_ptr<Config>(root);
  return py::capsule(keep, [](void* p) { delete static_cast<std::shared_ptr<Config>*>(p); });
}

// The loader's message for an unknown key (with the closest key suggested).
std::string UnknownKeyMessage(const std::string& path) {
  Config scratch;
  io::ConfigError error;
  if (io::SetConfigValues({path + "=null"}, &scratch, &error)) return "unknown key '" + path + "'";
  return error.message;
}

py::object GetAttribute(const std::shared_ptr<Config>& root, const std::string& prefix,
                        const std::string& name) {
  GetOp op{root, Join(prefix, name), py::handle(), py::object()};
  py::object owner = Owner(root);
  op.owner = owner;
  if (!VisitPath(root.get(), op.path, &op)) throw py::attribute_error(UnknownKeyMessage(op.path));
  return op.result;
}

// Assignment through the strict loader: the value as YAML, loaded as --set KEY=VALUE.
void SetAttribute(const std::shared_ptr<Config>& root, const std::string& prefix,
                  const std::string& name, const py::handle& value) {
  const std::string path = Join(prefix, name);
  KeysOp probe{path, {}};
  if (!VisitPath(root.get(), path, &probe)) throw py::attribute_error(UnknownKeyMessage(path));
  io::ConfigError error;
  if (!io::SetConfigValues({path + "=" + ToYaml(value)}, root.get(), &error)) {
    error.file.clear();  // an attribute, not a --set
    ThrowConfigError(error);
  }
}

py::list Dir(Config* config, const std::string& prefix) {
  KeysOp op{prefix, {}};
  VisitPath(config, prefix, &op);
  py::list names;
  for (const KeyInfo& k : op.keys)
    names.append(k.path.substr(prefix.empty() ? 0 : prefix.size() + 1));
  return names;
}

py::dict SectionDict(Config* config, const std::string& path) {
  DictOp op;
  VisitPath(config, path, &op);
  return op.result;
}

std::string Repr(const py::object& o) { return py::repr(o).cast<std::string>(); }

// help(tiltopt.Config): every key, its default and its doc, from Serialize().
std::string ConfigDoc() {
  std::string doc =
      "A tiltopt configuration (the keys of configs/default.yaml), with attribute access.\n\n"
      "    cfg = tiltopt.Config()                    # the built-in defaults\n"
      "    cfg = tiltopt.load_config('configs/paper/line_fixed_modified.yaml')\n"
      "    cfg.gait.type = 'cat_trot_continuous'     # checked as --set gait.type=...\n"
      "    cfg.controller.attitude.k1[0] = 50        # vectors are numpy views\n"
      "    cfg.to_dict(); cfg.to_yaml(); tiltopt.Config.from_dict(d)\n\n"
      "Assignments are checked like `--set` (type, choice, key); impossible values (a\n"
      "negative mass, settle_time past duration) when the config is used.\n\n"
      "Keys (default, meaning):\n";
  Config defaults;
  KeyInfoLister lister("", true);
  defaults.Serialize(&lister);
  for (const KeyInfo& k : lister.keys_) {
    doc += "  " + k.path + " = " + Repr(ConfigValue(defaults, k.path)) + "\n      " + k.doc;
    if (!k.choices.empty()) {
      std::string words;
      for (const std::string& c : k.choices) words += (words.empty() ? "" : ", ") + c;
      doc += " (one of " + words + ")";
    }
    doc += "\n";
  }
  return doc;
}

std::string QuoteString(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\x%02x", static_cast<unsigned char>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string FloatToYaml(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  return Repr(py::float_(v));  // Python's repr: the shortest text that reads back as v
}

Config FromDict(const py::dict& d) {
  Config config;
  io::ConfigError error;
  if (!io::LoadConfigFromString(ToYaml(d), "<dict>", {}, &config, &error)) {
    error.line = 0;  // a line of our YAML rendering, not of anything the caller wrote
    ThrowConfigError(error);
  }
  return config;
}

}  // namespace

[[noreturn]] void ThrowConfigError(const io::ConfigError& error) {
  throw py::value_error(error.ToString());
}

std::string ToYaml(const py::handle& value) {
  if (value.is_none()) return "null";
  if (py::isinstance<py::bool_>(value) ||
      py::isinstance(value, py::module_::import("numpy").attr("bool_"))) {
    return value.cast<bool>() ? "true" : "false";
  }
  if (py::isinstance<py::int_>(value)) return py::str(value).cast<std::string>();
  if (py::isinstance<py::float_>(value)) return FloatToYaml(value.cast<double>());
  if (py::isinstance<py::str>(value)) return QuoteString(value.cast<std::string>());
  if (py::isinstance<PyConfig>(value)) return ToYaml(value.attr("to_dict")());
  if (py::isinstance<PySection>(value)) return ToYaml(value.attr("to_dict")());
  if (py::isinstance<py::dict>(value)) {
    std::string out = "{";
    for (const auto& [k, v] : value.cast<py::dict>()) {
      if (!py::isinstance<py::str>(k)) {
        throw py::type_error("config keys must be strings, got " +
                             Repr(py::reinterpret_borrow<py::object>(k)));
      }
      out += (out.size() > 1 ? ", " : "") + QuoteString(k.cast<std::string>()) + ": " + ToYaml(v);
    }
    return out + "}";
  }
  const py::module_ numpy = py::module_::import("numpy");
  if (py::isinstance(value, numpy.attr("integer")))
    return py::str(py::int_(py::reinterpret_borrow<py::object>(value))).cast<std::string>();
  if (py::isinstance(value, numpy.attr("floating"))) return FloatToYaml(value.cast<double>());
  if (py::isinstance(value, numpy.attr("ndarray"))) return ToYaml(value.attr("tolist")());
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    std::string out = "[";
    for (const py::handle& item : value) out += (out.size() > 1 ? ", " : "") + ToYaml(item);
    return out + "]";
  }
  throw py::type_error("cannot use " + Repr(py::reinterpret_borrow<py::object>(value)) + " (" +
                       py::str(value.get_type().attr("__name__")).cast<std::string>() +
                       ") as a config value");
}

std::vector<std::string> Overrides(const py::object& set) {
  std::vector<std::string> out;
  if (set.is_none()) return out;
  if (py::isinstance<py::dict>(set)) {
    for (const auto& [k, v] : set.cast<py::dict>()) {
      out.push_back(py::str(k).cast<std::string>() + "=" + ToYaml(v));
    }
    return out;
  }
  if (py::isinstance<py::str>(set)) {
    throw py::type_error("set= takes a list of 'KEY=VALUE' strings (or a dict), not one string");
  }
  for (const py::handle& item : set) {
    if (!py::isinstance<py::str>(item)) {
      throw py::type_error("set= items must be 'KEY=VALUE' strings, got " +
                           Repr(py::reinterpret_borrow<py::object>(item)));
    }
    out.push_back(item.cast<std::string>());
  }
  return out;
}

std::string PathArgument(const py::object& path) {
  if (path.is_none()) return "";
  return py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>();
}

Config ResolveConfig(const py::object& config, const py::object& set) {
  const std::vector<std::string> overrides = Overrides(set);
  Config resolved;
  io::ConfigError error;
  if (py::isinstance<PyConfig>(config) || py::isinstance<py::dict>(config)) {
    resolved = py::isinstance<PyConfig>(config) ? *config.cast<PyConfig&>().config
                                                : FromDict(config.cast<py::dict>());
    if (!io::SetConfigValues(overrides, &resolved, &error) ||
        !io::ValidateConfig(resolved, &error)) {
      ThrowConfigError(error);
    }
    return resolved;
  }
  if (!config.is_none() && !py::isinstance<py::str>(config) && !py::hasattr(config, "__fspath__")) {
    throw py::type_error("config must be a tiltopt.Config, a dict, a path or None, not " +
                         py::str(config.get_type().attr("__name__")).cast<std::string>());
  }
  if (!io::LoadConfig(PathArgument(config), overrides, &resolved, &error)) {
    ThrowConfigError(error);
  }
  return resolved;
}

std::vector<std::string> AsOverrides(const Config& config) {
  std::vector<std::string> out;
  for (const std::string& key : io::ConfigKeys()) {
    out.push_back(key + "=" + ToYaml(ConfigValue(config, key)));
  }
  return out;
}

py::object ConfigValue(const Config& config, const std::string& path) {
  std::string key = path;
  std::optional<size_t> index;
  if (const size_t bracket = key.find('['); bracket != std::string::npos) {
    index = std::stoul(key.substr(bracket + 1));
    key = key.substr(0, bracket);
  }
  Config copy = config;
  DictOp op;
  if (!VisitPath(&copy, key, &op)) throw py::key_error(path);
  if (index) return op.result[py::int_(*index)];
  return op.result;
}

py::object NewConfig(const Config& config) {
  return py::cast(PyConfig{std::make_shared<Config>(config)});
}

// tiltopt.ConfigSection: a view of one section.
void BindSection(py::module_& m) {
  py::class_<PySection>(m, "ConfigSection",
                        "One section of a tiltopt.Config (cfg.gait, cfg.controller.attitude): a "
                        "view, so assigning to it changes the config. See help(tiltopt.Config) "
                        "for the keys.")
      .def("__getattr__",
           [](const PySection& s, const std::string& name) {
             return GetAttribute(s.root, s.path, name);
           })
      .def("__setattr__",
           [](const PySection& s, const std::string& name, const py::object& value) {
             SetAttribute(s.root, s.path, name, value);
           })
      .def("__dir__", [](const PySection& s) { return Dir(s.root.get(), s.path); })
      .def(
          "to_dict", [](const PySection& s) { return SectionDict(s.root.get(), s.path); },
          "The section as a dict of plain values (vectors as lists).")
      .def_property_readonly(
          "path", [](const PySection& s) { return s.path; },
          "The section's dot path, e.g. 'controller.attitude'.")
      .def("__repr__", [](const PySection& s) {
        return "<tiltopt.ConfigSection " + s.path + " " + Repr(SectionDict(s.root.get(), s.path)) +
               ">";
      });
}

PyConfig CopyOf(const PyConfig& c) { return PyConfig{std::make_shared<Config>(*c.config)}; }

// tiltopt.Config as a value: copies, equality by content and pickling (as YAML).
void BindConfigValue(py::class_<PyConfig>& config) {
  config.def("copy", CopyOf, "An independent copy.")
      .def("__copy__", CopyOf)
      .def("__deepcopy__", [](const PyConfig& c, const py::object&) { return CopyOf(c); })
      .def("__eq__",
           [](const PyConfig& a, const PyConfig& b) {
             return io::ConfigToYaml(*a.config) == io::ConfigToYaml(*b.config);
           })
      .def("__repr__",
           [](const PyConfig& c) {
             const Config& k = *c.config;
             return "<tiltopt.Config gait.type=" + k.gait.type +
                    " controller.decoupler=" + k.controller.decoupler +
                    " reference.type=" + k.reference.type + "; to_yaml() shows every key>";
           })
      .def(py::pickle([](const PyConfig& c) { return io::ConfigToYaml(*c.config); },
                      [](const std::string& yaml) {
                        Config loaded;
                        io::ConfigError error;
                        if (!io::LoadConfigFromString(yaml, "<pickle>", {}, &loaded, &error)) {
                          ThrowConfigError(error);
                        }
                        return PyConfig{std::make_shared<Config>(loaded)};
                      }));
  // __eq__ without __hash__: configs are mutable, so unhashable.
  config.attr("__hash__") = py::none();
}

// tiltopt.Config: attribute access by the keys of the one list (config.h Serialize), dicts,
// YAML, overrides and validation; then its value semantics (BindConfigValue).
void BindConfigClass(py::module_& m) {
  py::class_<PyConfig> config(m, "Config", ConfigDoc().c_str());
  config
      .def(py::init([] { return PyConfig{std::make_shared<Config>()}; }),
           "The built-in defaults (configs/default.yaml).")
      .def("__getattr__", [](const PyConfig& c,
                             const std::string& name) { return GetAttribute(c.config, "", name); })
      .def("__setattr__", [](const PyConfig& c, const std::string& name,
                             const py::object& value) { SetAttribute(c.config, "", name, value); })
      .def("__dir__",
           [](const PyConfig& c) {
             py::list names = Dir(c.config.get(), "");
             for (const char* method :
                  {"to_dict", "to_yaml", "from_dict", "copy", "set", "validate"}) {
               names.append(method);
             }
             return names;
           })
      .def(
          "to_dict", [](const PyConfig& c) { return SectionDict(c.config.get(), ""); },
          "Every key as a nested dict of plain values (vectors as lists); "
          "Config.from_dict(cfg.to_dict()) == cfg.")
      .def(
          "to_yaml", [](const PyConfig& c) { return io::ConfigToYaml(*c.config); },
          "The config as YAML, every key (what config.yaml of a run holds).")
      .def_static(
          "from_dict",
          [](const py::dict& d) { return PyConfig{std::make_shared<Config>(FromDict(d))}; },
          py::arg("d"),
          "A config from a (possibly partial) nested dict, loaded by the strict loader "
          "like a file: missing keys keep their defaults; unknown keys, wrong types and "
          "impossible values raise ValueError.")
      .def(
          "set",
          [](const PyConfig& c, const py::object& set) {
            io::ConfigError error;
            if (!io::SetConfigValues(Overrides(set), c.config.get(), &error)) {
              ThrowConfigError(error);
            }
          },
          py::arg("set"),
          "Applies overrides as --set does: a list of 'KEY=VALUE' (KEY a dot path, with an "
          "optional [i]) or a dict {key: value}.")
      .def(
          "validate",
          [](const PyConfig& c) {
            io::ConfigError error;
            if (!io::ValidateConfig(*c.config, &error)) ThrowConfigError(error);
          },
          "Raises ValueError naming the first impossible value (what simulate would reject).");
  BindConfigValue(config);
}

void BindConfig(py::module_& m) {
  BindSection(m);
  BindConfigClass(m);
  m.def(
      "load_config",
      [](const py::object& path, const py::object& set) {
        return NewConfig(ResolveConfig(path.is_none() ? py::object(py::none()) : path, set));
      },
      py::arg("path") = py::none(), py::arg("set") = py::none(),
      "Loads a YAML config (None: the built-in defaults) and applies `set` (a list of "
      "'KEY=VALUE' or a dict), exactly as `tiltopt simulate CONFIG --set ...` does. Raises "
      "ValueError with the command's message (file, line, key, suggestion).");
}

}  // namespace tiltopt::python
