// Strict YAML loading and saving of tiltopt::Config (yaml-cpp stays out of this header).
//
// One loader for every command: a config file (or the embedded defaults), then the
// `--set KEY=VALUE` overrides in order, each a dot path (with optional [i] index into a
// vector, e.g. controller.attitude.k1[0]) and a YAML value. Unknown keys are rejected with
// the closest valid key suggested, wrong types and impossible values (Validate()) are
// rejected naming the file, line and key.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"

namespace tiltopt::io {

// Where and why a config was rejected.
struct ConfigError {
  std::string file;     // the config path, or "--set" for an override, or "<defaults>"
  int line = 0;         // 1-based line in `file`; 0 when unknown (e.g. a default value)
  std::string key;      // dot path of the offending key, may be empty (e.g. file missing)
  std::string message;  // what is wrong, with a suggestion where one exists
  // "FILE:LINE: key 'KEY': MESSAGE" (parts omitted when unknown).
  std::string ToString() const;
};

// Loads `path` (empty: the embedded defaults, i.e. a default-constructed Config) and applies
// `overrides` ("KEY=VALUE"). Returns false and fills *error on the first problem found;
// *config is then left unchanged.
bool LoadConfig(const std::string& path, const std::vector<std::string>& overrides, Config* config,
                ConfigError* error);

// The same from YAML text (`source_name` names it in errors).
bool LoadConfigFromString(const std::string& yaml, const std::string& source_name,
                          const std::vector<std::string>& overrides, Config* config,
                          ConfigError* error);

// Sets `overrides` ("KEY=VALUE") on *config, each key and value checked exactly as by --set,
// but without Validate(): for building a config one key at a time (the Python module's
// attributes), where a value may be out of range until another key is set (sim.settle_time
// against sim.duration). On failure *config is unchanged.
bool SetConfigValues(const std::vector<std::string>& overrides, Config* config, ConfigError* error);

// Validate() as a ConfigError naming the first offending key (file and line unknown).
bool ValidateConfig(const Config& config, ConfigError* error);

// The fully resolved config as YAML (every key, loadable by LoadConfig with the same result).
std::string ConfigToYaml(const Config& config);

// Every valid dot path, in Serialize order (for help texts and suggestions).
std::vector<std::string> ConfigKeys();

// Reads an input file (a config, a problem) whole; on failure *error is "cannot open WHAT:
// reason" (WHAT e.g. "config"). In a distributed run (tiltopt/core/batch.h) rank 0 alone
// reads it and broadcasts the bytes, or the error, to the other ranks, so every rank parses
// and validates the same input (a collective call there, like a batch).
bool ReadInputFile(const std::string& path, const std::string& what, std::string* text,
                   std::string* error);

// Levenshtein distance, for "did you mean" suggestions.
size_t EditDistance(const std::string& a, const std::string& b);

}  // namespace tiltopt::io
