// The three archives that walk the config structs' Serialize() methods (protocol at the top
// of tiltopt/core/config.h): a key lister, a strict YAML loader and a YAML writer. Private
// to the io layer; the public entry points are in tiltopt/io/config_io.h.
//
// The loader never throws and stops at the first problem: every visit returns at once once
// LoadContext::error is set, so a rejected file leaves the (copied) target half-filled and
// the caller throws the copy away.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <algorithm>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/io/config_io.h"

namespace tiltopt::io::internal {

// ---- helpers (yaml_archive.cc)

// `prefix.name`, or `name` at the top level.
std::string JoinPath(const std::string& prefix, const std::string& name);

// Shortest text that parses back to exactly `v` (std::to_chars), with YAML's .nan/.inf.
std::string FormatDouble(double v);

// Strict scalar conversions: plain (unquoted) YAML 1.2 core-schema spellings only, so
// `mass: "0.5"` or `trajectory: yes` are rejected instead of silently converted. On failure
// *why (may be null) gets a short reason to append to "expected ...".
bool ParseDouble(const YAML::Node& node, double* out, std::string* why);
bool ParseInt(const YAML::Node& node, int* out, std::string* why);
bool ParseBool(const YAML::Node& node, bool* out);

// How a node looks, for "expected X, got Y": "'abc'", "null", "a list of 2 items", ...
std::string Describe(const YAML::Node& node);

// 1-based line of a node or key, 0 when the node has no position (built, not parsed).
int LineOf(const YAML::Node& node);

// Parses `yaml` as exactly one YAML document into *root (an empty text gives a null node).
// On a syntax error or several documents returns false with *line (1-based, 0 unknown) and
// *message set.
bool ParseSingleDocument(const std::string& yaml, YAML::Node* root, int* line,
                         std::string* message);

// Input files (configs, problems, a problem's base) are read only when regular files of at
// most this size: /dev/zero or a FIFO would never end, a huge file would exhaust memory.
inline constexpr size_t kMaxInputFileBytes = 1 << 20;

// True when `path` is a regular file of at most kMaxInputFileBytes; otherwise false with
// *error = "cannot open WHAT: reason" / "cannot read WHAT: it is a directory, ..." (WHAT
// e.g. "config", "problem").
bool CheckInputFile(const std::string& path, const std::string& what, std::string* error);

// Reads the whole file at `path` after CheckInputFile. On failure returns false with *error.
bool ReadTextFile(const std::string& path, const std::string& what, std::string* text,
                  std::string* error);

// Offset of the first byte of `s` that is not valid UTF-8, or std::string::npos.
size_t FindInvalidUtf8(const std::string& s);

// `text` itself when short, else its first `max_chars` bytes, "..." and its length: user
// values echoed in messages (a 100 kB string gives a line, not 100 kB).
inline constexpr size_t kMaxEchoedChars = 60;
std::string Shorten(const std::string& text, size_t max_chars = kMaxEchoedChars);

// A new mapping with the entries of `map` (the same key and value nodes, in order), but
// `name` bound to `value` (appended when absent). Writing through operator[] instead would
// assign into the value node itself, which YAML aliases share with every other place that
// names it (`initial: *s` would change with `reference.setpoint`); the key nodes kept keep
// their lines for messages.
YAML::Node WithEntry(const YAML::Node& map, const std::string& name, const YAML::Node& value);
// The same for element `index` of a sequence (which must have it).
YAML::Node WithElement(const YAML::Node& sequence, size_t index, const YAML::Node& value);
// `node` with the mapping path path[i..] set to `value`, every mapping on the way rebuilt
// by WithEntry; a missing or non-mapping node on the way becomes a new mapping, and the dot
// path of the topmost one (below `prefix`) is stored in *created if it is still empty.
YAML::Node WithPath(const YAML::Node& node, const std::vector<std::string>& path, size_t i,
                    const YAML::Node& value, const std::string& prefix, std::string* created);

// The first key that appears twice in one mapping of a parsed tree, with both lines.
struct DuplicateKey {
  std::string path;    // dot path of the key, e.g. "vehicle.mass" or "parameters[0].name"
  int line = 0;        // of the second occurrence
  int first_line = 0;  // of the first
};
bool FindDuplicateKey(const YAML::Node& root, DuplicateKey* found);

// Levenshtein distance.
size_t EditDistance(const std::string& a, const std::string& b);

// The candidate closest to `word` if it is close enough to be a likely typo, else null.
const std::string* ClosestMatch(const std::string& word,
                                const std::vector<std::string>& candidates);

// "a, b, c".
std::string JoinWords(const std::vector<std::string>& words);

// "unknown key 'vehicle.mas'; did you mean 'vehicle.mass'?" or, with nothing close, the list
// of valid keys at that level. `prefix` is the dot path of the mapping holding `name`.
std::string UnknownKeyMessage(const std::string& prefix, const std::string& name,
                              const std::vector<std::string>& valid);

// ---- key lister

// Collects key names: recursive, every leaf dot path (ConfigKeys()); otherwise only the
// names directly in one struct, sub-structs included (the valid keys of one mapping).
class KeyLister {
 public:
  explicit KeyLister(bool recursive, std::string prefix = "")
      : recursive_(recursive), prefix_(std::move(prefix)) {}

  template <typename T>
  void Visit(const char* name, T* /*value*/, const char* /*doc*/) {
    keys_.push_back(JoinPath(prefix_, name));
  }
  void VisitChoice(const char* name, std::string* /*value*/,
                   const std::vector<std::string>& /*choices*/, const char* /*doc*/) {
    keys_.push_back(JoinPath(prefix_, name));
  }
  template <typename S>
  void VisitStruct(const char* name, S* sub) {
    if (!recursive_) {
      keys_.push_back(name);
      return;
    }
    KeyLister inner(true, JoinPath(prefix_, name));
    sub->Serialize(&inner);
    keys_.insert(keys_.end(), inner.keys_.begin(), inner.keys_.end());
  }

  const std::vector<std::string>& keys() const { return keys_; }

 private:
  bool recursive_;
  std::string prefix_;
  std::vector<std::string> keys_;
};

// ---- loader

struct Origin {
  std::string file;
  int line = 0;
};

// State shared by the loaders of one load.
struct LoadContext {
  std::string file;  // source name of the parsed text
  // Dot paths whose whole subtree was written by a --set override (the override's key, or
  // the topmost mapping it had to create). Anything at or below them came from "--set".
  std::vector<std::string> override_roots;
  // Every leaf key present in the loaded tree, in Serialize order, and where it was set.
  std::vector<std::pair<std::string, Origin>> origins;
  std::optional<ConfigError> error;  // the first problem; loading stops there

  // Where the value at `path` came from, `file_line` being its line in the parsed text.
  Origin OriginOf(const std::string& path, int file_line) const {
    for (const std::string& root : override_roots) {
      if (path == root || path.compare(0, root.size() + 1, root + ".") == 0) {
        return {"--set", 0};
      }
    }
    return {file, file_line};
  }
  void Fail(const Origin& origin, const std::string& key, const std::string& message) {
    if (!error) error = ConfigError{origin.file, origin.line, key, message};
  }
};

// Loads one YAML mapping into one struct. Keys absent from the mapping keep the struct's
// current (default) values; unknown, duplicate or mistyped keys set ctx->error.
class YamlLoader {
 public:
  // Loads `node` into *s. `node` may be null or undefined (all defaults, so an empty section
  // `vehicle:` is accepted); anything else but a mapping is an error at `line` (the line of
  // the key introducing it).
  template <typename S>
  static void LoadStruct(const YAML::Node& node, const std::string& prefix, int line, S* s,
                         LoadContext* ctx) {
    if (ctx->error || !node.IsDefined() || node.IsNull()) return;
    KeyLister lister(false);
    s->Serialize(&lister);
    const std::vector<std::string>& names = lister.keys();
    if (!node.IsMap()) {
      ctx->Fail(ctx->OriginOf(prefix, line), prefix,
                "expected a mapping with keys " + JoinWords(names) + ", got " + Describe(node));
      return;
    }
    std::vector<Entry> entries;
    for (YAML::const_iterator it = node.begin(); it != node.end(); ++it) {
      // A copy (a Node is a handle): yaml-cpp's operator-> returns a proxy by value, so a
      // reference to it->first dangles after this statement (ASan: stack-use-after-scope).
      const YAML::Node key = it->first;
      const int key_line = LineOf(key);
      if (!key.IsScalar()) {
        ctx->Fail(ctx->OriginOf(prefix, key_line), prefix,
                  "keys must be plain names, got " + Describe(key));
        return;
      }
      const std::string& name = key.Scalar();
      const std::string path = JoinPath(prefix, name);
      if (std::find(names.begin(), names.end(), name) == names.end()) {
        ctx->Fail(ctx->OriginOf(path, key_line), path, UnknownKeyMessage(prefix, name, names));
        return;
      }
      // yaml-cpp keeps duplicate keys and lookups return the first, so a second `mass:`
      // would be silently ignored.
      for (const Entry& seen : entries) {
        if (seen.name == name) {
          ctx->Fail(ctx->OriginOf(path, key_line), path,
                    "duplicate key (first set on line " + std::to_string(seen.line) + ")");
          return;
        }
      }
      entries.push_back({name, key_line, it->second});
    }
    YamlLoader loader(prefix, std::move(entries), ctx);
    s->Serialize(&loader);
  }

  void Visit(const char* name, double* value, const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* /*line*/, std::string* why) {
      std::string reason;
      if (ParseDouble(n, value, &reason)) return true;
      *why = "expected a number, got " + Describe(n) + reason;
      return false;
    });
  }
  void Visit(const char* name, int* value, const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* /*line*/, std::string* why) {
      std::string reason;
      if (ParseInt(n, value, &reason)) return true;
      *why = "expected an integer, got " + Describe(n) + reason;
      return false;
    });
  }
  void Visit(const char* name, bool* value, const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* /*line*/, std::string* why) {
      if (ParseBool(n, value)) return true;
      *why = "expected true or false, got " + Describe(n);
      return false;
    });
  }
  void Visit(const char* name, std::string* value, const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* /*line*/, std::string* why) {
      return ParseString(n, value, why);
    });
  }
  template <int N, int Options, int MaxRows, int MaxCols>
  void Visit(const char* name, Eigen::Matrix<double, N, 1, Options, MaxRows, MaxCols>* value,
             const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* line, std::string* why) {
      return ParseVector(n, value, line, why, "");
    });
  }
  // Null unsets the optional; anything else must be a valid T.
  void Visit(const char* name, std::optional<double>* value, const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* /*line*/, std::string* why) {
      if (n.IsNull()) {
        value->reset();
        return true;
      }
      double v = 0.0;
      std::string reason;
      if (!ParseDouble(n, &v, &reason)) {
        *why = "expected null or a number, got " + Describe(n) + reason;
        return false;
      }
      *value = v;
      return true;
    });
  }
  template <int N, int Options, int MaxRows, int MaxCols>
  void Visit(const char* name,
             std::optional<Eigen::Matrix<double, N, 1, Options, MaxRows, MaxCols>>* value,
             const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* line, std::string* why) {
      if (n.IsNull()) {
        value->reset();
        return true;
      }
      Eigen::Matrix<double, N, 1, Options, MaxRows, MaxCols> v;
      if (!ParseVector(n, &v, line, why, "null or ")) return false;
      *value = v;
      return true;
    });
  }
  void VisitChoice(const char* name, std::string* value, const std::vector<std::string>& choices,
                   const char* /*doc*/) {
    Load(name, [&](const YAML::Node& n, int* /*line*/, std::string* why) {
      std::string word;
      if (!ParseString(n, &word, why)) return false;
      if (std::find(choices.begin(), choices.end(), word) == choices.end()) {
        *why = "expected one of " + JoinWords(choices) + ", got '" + Shorten(word) + "'";
        if (const std::string* close = ClosestMatch(word, choices)) {
          *why += "; did you mean '" + *close + "'?";
        }
        return false;
      }
      *value = word;
      return true;
    });
  }
  template <typename S>
  void VisitStruct(const char* name, S* sub) {
    const Entry* e = Find(name);
    if (e == nullptr || ctx_->error) return;
    LoadStruct(e->value, JoinPath(prefix_, name), e->line, sub, ctx_);
  }

 private:
  struct Entry {
    std::string name;
    int line;  // of the key
    YAML::Node value;
  };

  YamlLoader(std::string prefix, std::vector<Entry> entries, LoadContext* ctx)
      : prefix_(std::move(prefix)), entries_(std::move(entries)), ctx_(ctx) {}

  const Entry* Find(const char* name) const {
    for (const Entry& e : entries_) {
      if (e.name == name) return &e;
    }
    return nullptr;
  }

  // Looks `name` up and, if present, converts it with parse(node, &line, &why), recording
  // where it came from. `parse` may move `line` to the element at fault.
  template <typename Parse>
  void Load(const char* name, Parse parse) {
    const Entry* e = Find(name);
    if (e == nullptr || ctx_->error) return;
    const std::string path = JoinPath(prefix_, name);
    int line = e->line;
    std::string why;
    if (!parse(e->value, &line, &why)) {
      ctx_->Fail(ctx_->OriginOf(path, line), path, why);
      return;
    }
    ctx_->origins.emplace_back(path, ctx_->OriginOf(path, e->line));
  }

  static bool ParseString(const YAML::Node& n, std::string* out, std::string* why) {
    if (!n.IsScalar()) {
      *why = "expected a string, got " + Describe(n);
      return false;
    }
    *out = n.Scalar();
    return true;
  }

  template <typename Vector>
  static bool ParseVector(const YAML::Node& n, Vector* out, int* line, std::string* why,
                          const std::string& alternative) {
    const int size = static_cast<int>(Vector::RowsAtCompileTime);
    const std::string expected =
        "expected " + alternative + "a list of " + std::to_string(size) + " numbers";
    if (!n.IsSequence()) {
      *why = expected + ", got " + Describe(n);
      return false;
    }
    if (static_cast<int>(n.size()) != size) {
      *why = expected + ", got " + std::to_string(n.size());
      return false;
    }
    Vector v;
    for (int i = 0; i < size; ++i) {
      const YAML::Node element = n[i];
      std::string reason;
      if (!ParseDouble(element, &v[i], &reason)) {
        *why = expected + "; element [" + std::to_string(i) + "] is " + Describe(element) + reason +
               ", not a number";
        if (LineOf(element) > 0) *line = LineOf(element);
        return false;
      }
    }
    *out = v;
    return true;
  }

  std::string prefix_;
  std::vector<Entry> entries_;
  LoadContext* ctx_;
};

// ---- writer

// Emits every key: block mappings, vectors as flow sequences, doubles exactly.
class YamlWriter {
 public:
  explicit YamlWriter(YAML::Emitter* out) : out_(out) {}

  void Visit(const char* name, double* value, const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value << FormatDouble(*value);
  }
  void Visit(const char* name, int* value, const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value << std::to_string(*value);
  }
  void Visit(const char* name, bool* value, const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value << (*value ? "true" : "false");
  }
  void Visit(const char* name, std::string* value, const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value;
    WriteString(*value);
  }
  template <int N, int Options, int MaxRows, int MaxCols>
  void Visit(const char* name, Eigen::Matrix<double, N, 1, Options, MaxRows, MaxCols>* value,
             const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value;
    WriteVector(*value);
  }
  void Visit(const char* name, std::optional<double>* value, const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value;
    if (value->has_value()) {
      *out_ << FormatDouble(**value);
    } else {
      *out_ << YAML::Null;
    }
  }
  template <int N, int Options, int MaxRows, int MaxCols>
  void Visit(const char* name,
             std::optional<Eigen::Matrix<double, N, 1, Options, MaxRows, MaxCols>>* value,
             const char* /*doc*/) {
    *out_ << YAML::Key << name << YAML::Value;
    if (value->has_value()) {
      WriteVector(**value);
    } else {
      *out_ << YAML::Null;
    }
  }
  void VisitChoice(const char* name, std::string* value,
                   const std::vector<std::string>& /*choices*/, const char* /*doc*/) {
    Visit(name, value, nullptr);
  }
  template <typename S>
  void VisitStruct(const char* name, S* sub) {
    *out_ << YAML::Key << name << YAML::Value << YAML::BeginMap;
    sub->Serialize(this);
    *out_ << YAML::EndMap;
  }

 private:
  template <typename Vector>
  void WriteVector(const Vector& v) {
    *out_ << YAML::Flow << YAML::BeginSeq;
    for (int i = 0; i < v.size(); ++i) *out_ << FormatDouble(v[i]);
    *out_ << YAML::EndSeq;
  }
  void WriteString(const std::string& s) {
    // The emitter writes these plain, and plain they would read back as null, not a string.
    if (s.empty() || s == "~" || s == "null" || s == "Null" || s == "NULL") {
      *out_ << YAML::DoubleQuoted;
    }
    *out_ << s;
  }

  YAML::Emitter* out_;
};

}  // namespace tiltopt::io::internal
