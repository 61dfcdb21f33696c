#include "yaml_archive.h"

#include <sys/stat.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <system_error>
#include <unordered_map>
#include <unordered_set>

namespace tiltopt::io::internal {
namespace {

bool IsDigit(char c) { return c >= '0' && c <= '9'; }

// A plain scalar: yaml-cpp tags quoted scalars "!" (YAML's non-specific tag), plain ones "?".
// Quoted text is a string by YAML's rules, so it is never taken as a number or a bool.
bool IsPlainScalar(const YAML::Node& node) { return node.IsScalar() && node.Tag() != "!"; }

size_t SkipDigits(const std::string& s, size_t i) {
  while (i < s.size() && IsDigit(s[i])) ++i;
  return i;
}

// YAML 1.2 core-schema int or float: [-+]? (\.[0-9]+ | [0-9]+ (\.[0-9]*)?) ([eE][-+]?[0-9]+)?
// std::from_chars alone would also take "inf", "nan" and hex floats.
bool IsDecimal(const std::string& s) {
  size_t i = 0;
  if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
  const size_t int_begin = i;
  i = SkipDigits(s, i);
  size_t digits = i - int_begin;
  if (i < s.size() && s[i] == '.') {
    const size_t frac_begin = ++i;
    i = SkipDigits(s, i);
    digits += i - frac_begin;
  }
  if (digits == 0) return false;
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
    const size_t exp_begin = i;
    i = SkipDigits(s, i);
    if (i == exp_begin) return false;
  }
  return i == s.size();
}

}  // namespace

std::string JoinPath(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

std::string FormatDouble(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  // Shortest decimal that reads back as exactly v (and locale-independent, unlike printf).
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof(buffer), v);
  return std::string(buffer, r.ptr);
}

bool ParseDouble(const YAML::Node& node, double* out, std::string* why) {
  if (!IsPlainScalar(node)) return false;
  const std::string& s = node.Scalar();
  if (s == ".nan" || s == ".NaN" || s == ".NAN") {
    *out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  const bool negative = !s.empty() && s[0] == '-';
  const std::string unsigned_part = (!s.empty() && (s[0] == '-' || s[0] == '+')) ? s.substr(1) : s;
  if (unsigned_part == ".inf" || unsigned_part == ".Inf" || unsigned_part == ".INF") {
    *out = negative ? -std::numeric_limits<double>::infinity()
                    : std::numeric_limits<double>::infinity();
    return true;
  }
  if (!IsDecimal(s)) return false;
  // from_chars takes a '-' but not a '+'.
  const char* first = s.data() + (s[0] == '+' ? 1 : 0);
  double v = 0.0;
  const std::from_chars_result r = std::from_chars(first, s.data() + s.size(), v);
  if (r.ec == std::errc::result_out_of_range) {
    if (why) *why = " (out of the range of a double)";
    return false;
  }
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return false;
  *out = v;
  return true;
}

bool ParseInt(const YAML::Node& node, int* out, std::string* why) {
  if (!IsPlainScalar(node)) return false;
  const std::string& s = node.Scalar();
  const size_t begin = (!s.empty() && (s[0] == '+' || s[0] == '-')) ? 1 : 0;
  if (begin == s.size() || SkipDigits(s, begin) != s.size()) return false;
  const char* first = s.data() + (s[0] == '+' ? 1 : 0);
  int v = 0;
  const std::from_chars_result r = std::from_chars(first, s.data() + s.size(), v);
  if (r.ec == std::errc::result_out_of_range) {
    if (why) *why = " (out of the range of an int)";
    return false;
  }
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return false;
  *out = v;
  return true;
}

bool ParseBool(const YAML::Node& node, bool* out) {
  // YAML 1.2 core schema only: YAML 1.1's yes/no/on/off are the classic surprise (`no` as
  // false), so they are rejected rather than converted.
  if (!IsPlainScalar(node)) return false;
  const std::string& s = node.Scalar();
  if (s == "true" || s == "True" || s == "TRUE") {
    *out = true;
    return true;
  }
  if (s == "false" || s == "False" || s == "FALSE") {
    *out = false;
    return true;
  }
  return false;
}

std::string Describe(const YAML::Node& node) {
  if (!node.IsDefined()) return "nothing";
  if (node.IsNull()) return "null";
  if (node.IsSequence()) {
    return "a list of " + std::to_string(node.size()) + (node.size() == 1 ? " item" : " items");
  }
  if (node.IsMap()) return "a mapping";
  std::string text = node.Scalar();
  constexpr size_t kMaxShown = 40;
  if (text.size() > kMaxShown) text = text.substr(0, kMaxShown) + "...";
  if (!IsPlainScalar(node)) return "the quoted string \"" + text + "\"";
  return "'" + text + "'";
}

namespace {

// Records where each document starts; builds no nodes.
class DocumentStartRecorder : public YAML::EventHandler {
 public:
  std::vector<YAML::Mark> starts;
  void OnDocumentStart(const YAML::Mark& mark) override { starts.push_back(mark); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

// The start of every document of `yaml`, in order; throws YAML::ParserException. Stops at
// the first document that starts where the one before it did: yaml-cpp 0.7 (Debian 12)
// reports a null document without consuming a ',' outside a flow collection, so its
// LoadAll(",") loops forever, allocating (jbeder/yaml-cpp#1040, found by fuzz_config).
std::vector<YAML::Mark> DocumentStarts(const std::string& yaml) {
  std::istringstream in(yaml);
  YAML::Parser parser(in);
  DocumentStartRecorder recorder;
  while (parser.HandleNextDocument(recorder)) {
    const size_t n = recorder.starts.size();
    if (n >= 2 && recorder.starts[n - 1].pos == recorder.starts[n - 2].pos) break;
  }
  return recorder.starts;
}

}  // namespace

bool ParseSingleDocument(const std::string& yaml, YAML::Node* root, int* line,
                         std::string* message) {
  if (const size_t bad = FindInvalidUtf8(yaml); bad != std::string::npos) {
    *line = 1 + static_cast<int>(std::count(yaml.begin(), yaml.begin() + bad, '\n'));
    *message = "invalid UTF-8 (byte " + std::to_string(bad) + "): YAML text must be UTF-8";
    return false;
  }
  std::vector<YAML::Mark> starts;
  try {
    starts = DocumentStarts(yaml);
  } catch (const YAML::ParserException& e) {
    *line = e.mark.is_null() ? 0 : e.mark.line + 1;
    *message = "YAML syntax error: " + e.msg;
    return false;
  }
  const size_t n = starts.size();
  if (n >= 2 && starts[n - 1].pos == starts[n - 2].pos) {
    const size_t at = static_cast<size_t>(starts[n - 1].pos);
    *line = starts[n - 1].line + 1;
    *message = "YAML syntax error: unexpected '" + yaml.substr(at, 1) + "'";
    return false;
  }
  if (n > 1) {
    *line = starts[1].line + 1;
    *message = "expected one YAML document, found " + std::to_string(n);
    return false;
  }
  *root = YAML::Load(yaml);  // the one document (a null node for an empty text)
  return true;
}

int LineOf(const YAML::Node& node) {
  if (!node.IsDefined()) return 0;
  const YAML::Mark mark = node.Mark();
  return mark.is_null() ? 0 : mark.line + 1;
}

bool CheckInputFile(const std::string& path, const std::string& what, std::string* error) {
  // stat, not the path's name: /dev/zero, a FIFO or a directory would be read forever or not
  // at all, and a multi-gigabyte file would only exhaust memory before the parser rejects it.
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) {
    *error = "cannot open " + what + ": " + std::strerror(errno);
    return false;
  }
  if (!S_ISREG(st.st_mode)) {
    const char* kind = S_ISDIR(st.st_mode)    ? "a directory"
                       : S_ISCHR(st.st_mode)  ? "a character device"
                       : S_ISBLK(st.st_mode)  ? "a block device"
                       : S_ISFIFO(st.st_mode) ? "a FIFO"
                       : S_ISSOCK(st.st_mode) ? "a socket"
                                              : "not a regular file";
    *error = "cannot read " + what + ": it is " + std::string(kind) + ", not a regular file";
    return false;
  }
  if (static_cast<unsigned long long>(st.st_size) > kMaxInputFileBytes) {
    *error = "cannot read " + what + ": it is " + std::to_string(st.st_size) +
             " bytes, more than the limit of " + std::to_string(kMaxInputFileBytes) +
             " bytes (1 MiB) for a " + what + " file";
    return false;
  }
  return true;
}

bool ReadTextFile(const std::string& path, const std::string& what, std::string* text,
                  std::string* error) {
  if (!CheckInputFile(path, what, error)) return false;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    *error = "cannot open " + what + ": " + std::strerror(errno);
    return false;
  }
  // Read one byte past the limit: a file that grew since the stat is still refused.
  std::string buffer(kMaxInputFileBytes + 1, '\0');
  in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  if (in.bad()) {
    *error = "cannot read " + what + ": " + std::strerror(errno);
    return false;
  }
  buffer.resize(static_cast<size_t>(in.gcount()));
  if (buffer.size() > kMaxInputFileBytes) {
    *error = "cannot read " + what + ": it grew past the limit of " +
             std::to_string(kMaxInputFileBytes) + " bytes while being read";
    return false;
  }
  *text = std::move(buffer);
  return true;
}

size_t FindInvalidUtf8(const std::string& s) {
  // RFC 3629: no overlong forms, no surrogates, nothing above U+10FFFF.
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = p[i];
    size_t len = 0;
    unsigned char lo = 0x80, hi = 0xBF;  // range of the second byte
    if (c < 0x80) {
      ++i;
      continue;
    } else if (c >= 0xC2 && c <= 0xDF) {
      len = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
      if (c == 0xE0) lo = 0xA0;
      if (c == 0xED) hi = 0x9F;
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
      if (c == 0xF0) lo = 0x90;
      if (c == 0xF4) hi = 0x8F;
    } else {
      return i;
    }
    if (i + len > n || p[i + 1] < lo || p[i + 1] > hi) return i;
    for (size_t k = 2; k < len; ++k) {
      if (p[i + k] < 0x80 || p[i + k] > 0xBF) return i;
    }
    i += len;
  }
  return std::string::npos;
}

std::string Shorten(const std::string& text, size_t max_chars) {
  if (text.size() <= max_chars) return text;
  size_t cut = max_chars;
  // Do not split a UTF-8 sequence.
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return text.substr(0, cut) + "... (" + std::to_string(text.size()) + " characters)";
}

namespace {

// Depth-first over mappings and sequences; an aliased node is visited once (by its position
// in the text), so that neither a cycle nor an alias bomb makes the walk unbounded.
bool FindDuplicate(const YAML::Node& node, const std::string& path, int depth,
                   std::unordered_set<int>* seen, DuplicateKey* found) {
  if (!node.IsMap() && !node.IsSequence()) return false;
  const YAML::Mark mark = node.Mark();
  if (!mark.is_null() && !seen->insert(mark.pos).second) return false;
  if (depth > 200) return false;  // yaml-cpp's parser limits the nesting before this
  if (node.IsSequence()) {
    for (size_t i = 0; i < node.size(); ++i) {
      if (FindDuplicate(node[i], path + "[" + std::to_string(i) + "]", depth + 1, seen, found)) {
        return true;
      }
    }
    return false;
  }
  std::unordered_map<std::string, int> keys;  // name -> line
  for (YAML::const_iterator it = node.begin(); it != node.end(); ++it) {
    const YAML::Node key = it->first;
    if (!key.IsScalar()) continue;  // the strict loaders reject it with its line
    const std::string child = JoinPath(path, key.Scalar());
    const auto [first, inserted] = keys.emplace(key.Scalar(), LineOf(key));
    if (!inserted) {
      *found = {child, LineOf(key), first->second};
      return true;
    }
    if (FindDuplicate(it->second, child, depth + 1, seen, found)) return true;
  }
  return false;
}

}  // namespace

YAML::Node WithEntry(const YAML::Node& map, const std::string& name, const YAML::Node& value) {
  YAML::Node out(YAML::NodeType::Map);
  bool replaced = false;
  if (map.IsMap()) {
    for (YAML::const_iterator it = map.begin(); it != map.end(); ++it) {
      const YAML::Node key = it->first;
      const bool match = !replaced && key.IsScalar() && key.Scalar() == name;
      out.force_insert(key, match ? value : YAML::Node(it->second));
      replaced = replaced || match;
    }
  }
  if (!replaced) out.force_insert(name, value);
  return out;
}

YAML::Node WithElement(const YAML::Node& sequence, size_t index, const YAML::Node& value) {
  YAML::Node out(YAML::NodeType::Sequence);
  for (size_t i = 0; i < sequence.size(); ++i) out.push_back(i == index ? value : sequence[i]);
  return out;
}

YAML::Node WithPath(const YAML::Node& node, const std::vector<std::string>& path, size_t i,
                    const YAML::Node& value, const std::string& prefix, std::string* created) {
  if (i + 1 == path.size()) return WithEntry(node, path[i], value);
  const std::string here = JoinPath(prefix, path[i]);
  YAML::Node child(YAML::NodeType::Undefined);
  if (node.IsMap()) {
    const YAML::Node& const_node = node;
    const YAML::Node found = const_node[path[i]];  // const operator[]: no insertion
    if (found.IsDefined()) child.reset(found);
  }
  if (!child.IsMap()) {
    child.reset(YAML::Node(YAML::NodeType::Map));
    if (created->empty()) *created = here;
  }
  return WithEntry(node, path[i], WithPath(child, path, i + 1, value, here, created));
}

bool FindDuplicateKey(const YAML::Node& root, DuplicateKey* found) {
  std::unordered_set<int> seen;
  return FindDuplicate(root, "", 0, &seen, found);
}

size_t EditDistance(const std::string& a, const std::string& b) {
  // One row of the dynamic-programming table at a time.
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

const std::string* ClosestMatch(const std::string& word,
                                const std::vector<std::string>& candidates) {
  const std::string* best = nullptr;
  size_t best_distance = 0;
  for (const std::string& c : candidates) {
    const size_t d = EditDistance(word, c);
    if (best == nullptr || d < best_distance) {
      best = &c;
      best_distance = d;
    }
  }
  // A small edit relative to the word is a typo; a large one is a different word, and
  // suggesting it would only mislead.
  const size_t limit = std::max<size_t>(2, word.size() / 3);
  return (best != nullptr && best_distance <= limit) ? best : nullptr;
}

std::string JoinWords(const std::vector<std::string>& words) {
  std::string out;
  for (const std::string& w : words) {
    if (!out.empty()) out += ", ";
    out += w;
  }
  return out;
}

std::string UnknownKeyMessage(const std::string& prefix, const std::string& name,
                              const std::vector<std::string>& valid) {
  std::string message = "unknown key '" + JoinPath(prefix, name) + "'";
  if (const std::string* close = ClosestMatch(name, valid)) {
    return message + "; did you mean '" + JoinPath(prefix, *close) + "'?";
  }
  message += prefix.empty() ? "; valid top-level keys: " : "; valid keys in '" + prefix + "': ";
  return message + JoinWords(valid);
}

}  // namespace tiltopt::io::internal
