#include "tiltopt/io/config_io.h"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <utility>

#include "tiltopt/core/batch.h"
#include "yaml_archive.h"

namespace tiltopt::io {
namespace {

using internal::Describe;
using internal::JoinPath;
using internal::LineOf;
using internal::LoadContext;
using internal::Origin;

constexpr char kOverrideSource[] = "--set";
constexpr char kDefaultsSource[] = "<defaults>";
constexpr char kConfigObjectSource[] = "<config>";

ConfigError MakeError(std::string file, int line, std::string key, std::string message) {
  return ConfigError{std::move(file), line, std::move(key), std::move(message)};
}

std::string Trim(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  const size_t end = s.find_last_not_of(" \t");
  return s.substr(begin, end - begin + 1);
}

// Lookup without insertion: a non-const yaml-cpp operator[] adds the key (and turns a null
// or a sequence into a mapping), which must not happen while merely looking. A missing key
// gives a valid Undefined node rather than yaml-cpp's "zombie", on which reset() and Type()
// throw.
YAML::Node ConstChild(const YAML::Node& map, const std::string& key) {
  if (map.IsMap()) {
    YAML::Node child = map[key];  // const operator[]: no insertion
    if (child.IsDefined()) return child;
  }
  return YAML::Node(YAML::NodeType::Undefined);
}

std::vector<std::string> MapKeys(const YAML::Node& map) {
  std::vector<std::string> keys;
  for (YAML::const_iterator it = map.begin(); it != map.end(); ++it) {
    keys.push_back(it->first.Scalar());
  }
  return keys;
}

// One parsed `--set KEY=VALUE`.
struct Override {
  std::string key;                // as given, e.g. "controller.attitude.k1[0]"
  std::vector<std::string> path;  // {"controller", "attitude", "k1"}
  std::optional<size_t> index;    // 0
  YAML::Node value;
};

std::optional<ConfigError> ParseOverride(const std::string& text, Override* out) {
  if (internal::FindInvalidUtf8(text) != std::string::npos) {
    return MakeError(kOverrideSource, 0, "", "invalid UTF-8 in an override: it must be UTF-8");
  }
  const size_t eq = text.find('=');
  if (eq == std::string::npos) {
    return MakeError(kOverrideSource, 0, "",
                     "malformed override '" + internal::Shorten(text) + "': expected KEY=VALUE");
  }
  out->key = Trim(text.substr(0, eq));
  if (out->key.empty()) {
    return MakeError(kOverrideSource, 0, "",
                     "malformed override '" + internal::Shorten(text) + "': empty key before '='");
  }
  const auto malformed = [&](const std::string& why) {
    return MakeError(kOverrideSource, 0, out->key,
                     "malformed key: " + why +
                         " (expected a dot path like gait.type or "
                         "controller.attitude.k1[0])");
  };
  std::string key = out->key;
  const size_t bracket = key.find('[');
  if (bracket != std::string::npos) {
    const size_t close = key.find(']', bracket);
    if (close != key.size() - 1) return malformed("an index [i] may only end the key");
    const std::string digits = key.substr(bracket + 1, close - bracket - 1);
    if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos ||
        digits.size() > 9) {
      return malformed("index '" + internal::Shorten(digits) + "' is not a valid index");
    }
    out->index = std::stoul(digits);
    key = key.substr(0, bracket);
  }
  std::stringstream parts(key);
  std::string part;
  while (std::getline(parts, part, '.')) {
    if (part.empty() || part.find_first_of(" \t]") != std::string::npos) {
      return malformed("empty or invalid component");
    }
    out->path.push_back(part);
  }
  if (out->path.empty() || key.back() == '.') return malformed("empty or invalid component");
  try {
    out->value = YAML::Load(text.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    return MakeError(
        kOverrideSource, 0, out->key,
        "invalid YAML value '" + internal::Shorten(text.substr(eq + 1)) + "': " + e.msg);
  }
  return std::nullopt;
}

// Writes one override into `root` (a mapping), creating intermediate mappings as needed
// and replacing any non-mapping in the way: the override wins over the file. Records in
// *override_roots the subtree it wrote, so later errors and Validate() issues in it are
// reported as "--set". Type and key checks are left to the strict load that follows, except
// for an index, which needs the vector it indexes.
std::optional<ConfigError> ApplyOverride(const Override& o, const YAML::Node& defaults,
                                         YAML::Node* root,
                                         std::vector<std::string>* override_roots) {
  const std::string dot_path = o.index ? o.key.substr(0, o.key.find('[')) : o.key;
  YAML::Node default_value = defaults;
  if (o.index) {
    // Resolve the key in the schema (the written defaults) first: an unknown key gets the
    // same suggestion as in a file, and an element set on a key absent from the file starts
    // from the default vector.
    std::string prefix;
    for (const std::string& name : o.path) {
      if (!default_value.IsMap()) {
        return MakeError(
            kOverrideSource, 0, o.key,
            "unknown key '" + JoinPath(prefix, name) + "': '" + prefix + "' has no sub-keys");
      }
      const YAML::Node child = ConstChild(default_value, name);
      if (!child.IsDefined()) {
        return MakeError(kOverrideSource, 0, o.key,
                         internal::UnknownKeyMessage(prefix, name, MapKeys(default_value)));
      }
      default_value.reset(child);
      prefix = JoinPath(prefix, name);
    }
  }

  // The value the file has at the key, if any (read only).
  YAML::Node current(YAML::NodeType::Undefined);
  YAML::Node map;
  map.reset(*root);  // reset() rebinds; operator= would overwrite the node's contents
  for (size_t i = 0; i + 1 < o.path.size() && map.IsDefined(); ++i) {
    const YAML::Node child = ConstChild(map, o.path[i]);
    map.reset(child.IsMap() ? child : YAML::Node(YAML::NodeType::Undefined));
  }
  if (map.IsDefined()) current.reset(ConstChild(map, o.path.back()));

  // reset(), not operator=: assigning to a node that shares o.value would rewrite o.value.
  YAML::Node value;
  if (o.index) {
    YAML::Node base;
    base.reset(current.IsDefined() ? current : default_value);
    if (base.IsNull() && o.path.size() == 2 && o.path[0] == "plant") {
      // An unset plant vector is the vehicle's: an element set on it starts from that.
      base.reset(ConstChild(ConstChild(*root, "vehicle"), o.path.back()));
      if (!base.IsDefined()) base.reset(ConstChild(ConstChild(defaults, "vehicle"), o.path.back()));
    }
    if (!base.IsSequence()) {
      return MakeError(kOverrideSource, 0, o.key,
                       "cannot set an element: '" + dot_path + "' is " + Describe(base) +
                           ", not a list; set the whole list, e.g. " + dot_path + "=[...]");
    }
    if (*o.index >= base.size()) {
      return MakeError(kOverrideSource, 0, o.key,
                       "index " + std::to_string(*o.index) + " out of range: '" + dot_path +
                           "' has " + std::to_string(base.size()) + " elements");
    }
    value.reset(YAML::Clone(base));
    value[*o.index] = o.value;
  } else {
    value.reset(o.value);
  }
  std::string written_root;  // topmost mapping created or replaced, if any
  root->reset(internal::WithPath(*root, o.path, 0, value, "", &written_root));
  override_roots->push_back(written_root.empty() ? dot_path : written_root);
  return std::nullopt;
}

// Where the value Validate() complains about was set. An issue may name a whole section
// (e.g. "controller.altitude"): then the first key in it that was set explicitly.
Origin OriginOfIssue(const LoadContext& ctx, const std::string& key) {
  for (const auto& [path, origin] : ctx.origins) {
    if (path == key) return origin;
  }
  for (const auto& [path, origin] : ctx.origins) {
    if (path.compare(0, key.size() + 1, key + ".") == 0) return origin;
  }
  return {kDefaultsSource, 0};
}

// The loader proper; may throw YAML::Exception, which the caller turns into an error.
// `validate`: also reject impossible values (Validate()).
std::optional<ConfigError> Load(const std::string& yaml, const std::string& source_name,
                                const std::vector<std::string>& overrides, Config* config,
                                bool validate) {
  YAML::Node root;
  int parse_line = 0;
  std::string parse_message;
  if (!internal::ParseSingleDocument(yaml, &root, &parse_line, &parse_message)) {
    return MakeError(source_name, parse_line, "", parse_message);
  }
  if (root.IsDefined() && !root.IsNull() && !root.IsMap()) {
    internal::KeyLister sections(false);
    config->Serialize(&sections);
    return MakeError(source_name, LineOf(root), "",
                     "expected a mapping of sections (" + internal::JoinWords(sections.keys()) +
                         "), got " + Describe(root));
  }
  if (!root.IsMap()) root.reset(YAML::Node(YAML::NodeType::Map));
  // Before any --set: a duplicate in the file is the file's error, at its line, even when an
  // override replaces the key.
  if (internal::DuplicateKey d; internal::FindDuplicateKey(root, &d)) {
    return MakeError(source_name, d.line, d.path,
                     "duplicate key (first set on line " + std::to_string(d.first_line) + ")");
  }

  LoadContext ctx;
  ctx.file = source_name;
  // The schema with default values, for indexed overrides; written once when needed.
  std::optional<YAML::Node> defaults;
  for (const std::string& text : overrides) {
    Override o;
    if (std::optional<ConfigError> e = ParseOverride(text, &o)) return e;
    if (o.index && !defaults) defaults = YAML::Load(ConfigToYaml(Config{}));
    if (std::optional<ConfigError> e =
            ApplyOverride(o, defaults ? *defaults : YAML::Node(), &root, &ctx.override_roots)) {
      return e;
    }
  }

  internal::YamlLoader::LoadStruct(root, "", LineOf(root), config, &ctx);
  if (ctx.error) return ctx.error;
  if (!validate) return std::nullopt;

  const std::vector<ConfigIssue> issues = Validate(*config);
  if (!issues.empty()) {
    // An issue about several keys (a step count over sim.duration) is blamed on the first
    // of them that was set explicitly: that is the one the user changed.
    const ConfigIssue& issue = issues.front();
    std::string key = issue.key;
    Origin origin = OriginOfIssue(ctx, key);
    for (const std::string& related : issue.related) {
      if (origin.file != kDefaultsSource) break;
      origin = OriginOfIssue(ctx, related);
      key = related;
    }
    if (origin.file == kDefaultsSource) key = issue.key;
    return MakeError(origin.file, origin.line, key, issue.message);
  }
  return std::nullopt;
}

}  // namespace

std::string ConfigError::ToString() const {
  std::string out = file;
  if (line > 0) out += ":" + std::to_string(line);
  if (!out.empty()) out += ": ";
  if (!key.empty()) out += "key '" + internal::Shorten(key, 100) + "': ";
  return out + message;
}

bool LoadConfig(const std::string& path, const std::vector<std::string>& overrides, Config* config,
                ConfigError* error) {
  if (path.empty()) return LoadConfigFromString("", kDefaultsSource, overrides, config, error);
  std::string text, message;
  if (!ReadInputFile(path, "config", &text, &message)) {
    *error = MakeError(path, 0, "", message);
    return false;
  }
  return LoadConfigFromString(text, path, overrides, config, error);
}

namespace {

// LoadConfigFromString, optionally without Validate().
bool LoadChecked(const std::string& yaml, const std::string& source_name,
                 const std::vector<std::string>& overrides, bool validate, Config* config,
                 ConfigError* error) {
  // Missing keys take the defaults, not *config's values, and *config is only written once
  // everything passed.
  Config loaded;
  std::optional<ConfigError> failure;
  try {
    failure = Load(yaml, source_name, overrides, &loaded, validate);
  } catch (const YAML::Exception& e) {
    // Not expected (the loader checks node types before using them); kept so that a
    // yaml-cpp surprise is a config error, not a crash.
    failure = MakeError(source_name, e.mark.is_null() ? 0 : e.mark.line + 1, "",
                        std::string("YAML error: ") + e.msg);
  }
  if (failure) {
    *error = *failure;
    return false;
  }
  *config = loaded;
  return true;
}

}  // namespace

bool LoadConfigFromString(const std::string& yaml, const std::string& source_name,
                          const std::vector<std::string>& overrides, Config* config,
                          ConfigError* error) {
  return LoadChecked(yaml, source_name, overrides, /*validate=*/true, config, error);
}

bool SetConfigValues(const std::vector<std::string>& overrides, Config* config,
                     ConfigError* error) {
  // The config's own values are written out exactly (FormatDouble) and loaded back under
  // the overrides, so every key is checked as by --set and nothing else changes.
  return LoadChecked(ConfigToYaml(*config), kConfigObjectSource, overrides, /*validate=*/false,
                     config, error);
}

bool ValidateConfig(const Config& config, ConfigError* error) {
  const std::vector<ConfigIssue> issues = Validate(config);
  if (issues.empty()) return true;
  *error = MakeError("", 0, issues.front().key, issues.front().message);
  return false;
}

std::string ConfigToYaml(const Config& config) {
  Config copy = config;  // Serialize() is shared with the loader, hence non-const
  YAML::Emitter out;
  out.SetIndent(2);
  out.SetNullFormat(YAML::LowerNull);
  out << YAML::BeginMap;
  internal::YamlWriter writer(&out);
  copy.Serialize(&writer);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

std::vector<std::string> ConfigKeys() {
  Config config;
  internal::KeyLister lister(true);
  config.Serialize(&lister);
  return lister.keys();
}

bool ReadInputFile(const std::string& path, const std::string& what, std::string* text,
                   std::string* error) {
  const Distributor* d = ActiveDistributor();
  if (d == nullptr) return internal::ReadTextFile(path, what, text, error);
  std::string packet;
  if (d->rank() == 0) {
    char ok = internal::ReadTextFile(path, what, text, error) ? 1 : 0;
    Wire::Writer (&packet)(ok) (*text)(*error);
  }
  d->Broadcast(&packet);
  char ok = 0;
  Wire::Reader(packet)(ok) (*text)(*error);
  return ok != 0;
}

size_t EditDistance(const std::string& a, const std::string& b) {
  return internal::EditDistance(a, b);
}

}  // namespace tiltopt::io
