// `--set KEY=VALUE` on the command line: a configuration key overridden for one run (a parameter
// sweep), validated exactly like the file. The overrides are applied to the file's JSON document
// and the result goes through the same parser (core/config), so a value from --set meets the
// same type, range and requirement checks as one in the file; only the label of its messages
// differs ("--set /assist/scale: 9 is out of range: expected a number in [0.01, 1]").
// Start-up only.
#pragma once

#include <string>
#include <vector>

#include "app/run_config.h"

namespace suture {

struct ConfigOverride {
  std::string key;    // a key of the table, e.g. /assist/extraction_angle_rad
  std::string value;  // as written after the '='
};

// Splits "KEY=VALUE" at its first '='. false with *error (one line, no program prefix) when
// there is no '=' or the key is empty.
bool parse_config_override(const std::string& text, ConfigOverride* out, std::string* error);

enum class ConfigLoadFailure { kNone, kFile, kOverride };

// load_config(path), then each override checked on its own against the file (an unknown key, a
// section named as a key, a key given twice, a value of the wrong type or out of range: one
// message "--set KEY: ..." each), then all of them together. VALUE is JSON (0.7, true, [0, 0,
// 1]); for a string, path or enum key it is the text itself unless it is a JSON string
// ("..."), and a relative path resolves against the current directory, as a path on the
// command line does. *effective_text (may be null) is the configuration as run: the file's
// document with the overrides, as compact JSON with sorted keys (the study's identity hashes
// it). Returns what failed; on kNone *out is filled.
ConfigLoadFailure load_config_with_overrides(const char* path, const std::vector<ConfigOverride>& overrides,
                                             RunConfig* out, std::string* effective_text, ConfigErrors* errors);

}  // namespace suture
