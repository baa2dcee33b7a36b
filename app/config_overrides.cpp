// `--set KEY=VALUE` (config_overrides.h).
#include "app/config_overrides.h"
#include "app/run_config.h"

#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <set>

#include <nlohmann/json.hpp>

#include "app/config_file.h"
#include "core/config/config_messages.h"

namespace suture {

namespace {

using Json = nlohmann::json;

// Every key of a run (run_config.h), listed once.
const std::vector<BoundConfigKey>& all_keys() {
  static const std::vector<BoundConfigKey> keys = run_config_keys();
  return keys;
}

const ConfigKey* find_key(const std::string& path) {
  for (const BoundConfigKey& k : all_keys()) {
    if (path == k.path) return k.key;
  }
  return nullptr;
}

// The distinct names one level below `section` ("" = the root) in table order; empty when
// `section` is no section of the table.
std::vector<std::string> names_below(const std::string& section) {
  std::vector<std::string> names;
  const std::string prefix = section + "/";
  for (const BoundConfigKey& k : all_keys()) {
    const std::string& path = k.path;
    if (path.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string name = path.substr(prefix.size(), path.find('/', prefix.size()) - prefix.size());
    bool listed = false;
    for (const std::string& n : names) listed = listed || n == name;
    if (!listed) names.push_back(name);
  }
  return names;
}

// Why `key` names no key of the table, or "" when it does.
std::string unknown_key_problem(const std::string& key) {
  if (find_key(key)) return "";
  if (key.empty() || key[0] != '/') {
    return "unknown key (keys are JSON pointers from the top of the file, e.g. /assist/extraction_angle_rad)";
  }
  const std::vector<std::string> inside = names_below(key);
  if (!inside.empty()) {
    return "a section, not a key (expected one of its keys: " + config_text::join(inside) + ")";
  }
  // The deepest section above the key tells what could have been meant.
  std::string section = key.substr(0, key.rfind('/'));
  while (!section.empty() && names_below(section).empty()) section = section.substr(0, section.rfind('/'));
  return "unknown key (expected one of: " + config_text::join(names_below(section)) + (section.empty() ? "" : " under " + section) + ")";
}

std::string current_directory() {
  char cwd[4096];
  return getcwd(cwd, sizeof cwd) ? std::string(cwd) : std::string(".");
}

// As load_config resolves the file's relative paths: against the file's directory, absolute.
std::string directory_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  std::string dir = slash == std::string::npos ? "" : (slash == 0 ? "/" : path.substr(0, slash));
  if (dir.empty() || dir[0] != '/') dir = dir.empty() ? current_directory() : current_directory() + "/" + dir;
  return dir;
}

bool read_text(const char* path, std::string* text) {
  std::FILE* f = std::fopen(path, "rb");
  if (!f) return false;
  char buffer[65536];
  size_t n;
  text->clear();
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0) text->append(buffer, n);
  const bool ok = !std::ferror(f);
  std::fclose(f);
  return ok;
}

// The override's value as JSON: see load_config_with_overrides.
Json value_of(const ConfigKey& key, const std::string& value) {
  const bool textual = key.type == ConfigType::kString || key.type == ConfigType::kPath || key.type == ConfigType::kEnum;
  if (!textual || (!value.empty() && value[0] == '"')) {
    Json parsed = Json::parse(value, nullptr, /*allow_exceptions=*/false);
    // Not JSON: carried as a string, so the parser words the mismatch ("got string \"abc\"").
    if (!parsed.is_discarded()) {
      if (key.type == ConfigType::kPath && parsed.is_string()) return value_of(key, parsed.get<std::string>());
      return parsed;
    }
  }
  if (key.type == ConfigType::kPath && !value.empty() && value[0] != '/') return current_directory() + "/" + value;
  return value;
}

// The parser's "LABEL: /pointer: what" as "--set /pointer: what".
void add_override_messages(const ConfigErrors& found, const std::string& label, ConfigErrors* errors) {
  for (const std::string& m : found.messages) {
    if (!errors) return;
    errors->add(m.compare(0, label.size() + 2, label + ": ") == 0 ? "--set " + m.substr(label.size() + 2) : m);
  }
}

}  // namespace

bool parse_config_override(const std::string& text, ConfigOverride* out, std::string* error) {
  const size_t equals = text.find('=');
  if (equals == std::string::npos || equals == 0) {
    *error = "--set '" + text + "': expected KEY=VALUE (e.g. --set /assist/extraction_angle_rad=0.7)";
    return false;
  }
  out->key = text.substr(0, equals);
  out->value = text.substr(equals + 1);
  return true;
}

ConfigLoadFailure load_config_with_overrides(const char* path, const std::vector<ConfigOverride>& overrides,
                                             RunConfig* out, std::string* effective_text, ConfigErrors* errors) {
  try {
    RunConfig from_file;
    if (!load_config(path, &from_file, errors)) return ConfigLoadFailure::kFile;
    std::string text;
    if (!read_text(path, &text)) {
      if (errors) errors->add(std::string(path) + ": cannot read it again");
      return ConfigLoadFailure::kFile;
    }
    // load_config accepted it: valid JSON, no duplicate keys.
    const Json file_document = Json::parse(text);
    const std::string base_dir = directory_of(path);

    Json document = file_document;
    bool ok = true;
    std::set<std::string> given;
    for (const ConfigOverride& o : overrides) {
      const std::string problem = unknown_key_problem(o.key);
      if (!problem.empty()) {
        if (errors) errors->add("--set " + o.key + ": " + problem);
        ok = false;
        continue;
      }
      if (!given.insert(o.key).second) {
        if (errors) errors->add("--set " + o.key + ": given twice (one value per key and run)");
        ok = false;
        continue;
      }
      const Json value = value_of(*find_key(o.key), o.value);
      Json alone = file_document;
      alone[Json::json_pointer(o.key)] = value;
      const std::string label = "--set";
      ConfigErrors found;
      if (!parse_config_text(alone.dump().c_str(), label.c_str(), base_dir.c_str(), nullptr, &found)) {
        add_override_messages(found, label, errors);
        ok = false;
        continue;
      }
      document[Json::json_pointer(o.key)] = value;
    }
    if (!ok) return ConfigLoadFailure::kOverride;

    // Each override is valid against the file; together they can still miss a key another one
    // requires (an arm made present without its model).
    const std::string effective = document.dump();
    const std::string label = std::string(path) + " with --set";
    RunConfig config;
    if (!parse_config_text(effective.c_str(), label.c_str(), base_dir.c_str(), &config, errors)) {
      return ConfigLoadFailure::kOverride;
    }
    std::snprintf(config.source_file, sizeof config.source_file, "%s", path);
    if (out) *out = config;
    if (effective_text) *effective_text = effective;
    return ConfigLoadFailure::kNone;
  } catch (const std::exception& e) {
    try {
      if (errors) errors->add(std::string(path ? path : "<config>") + ": internal error: " + e.what());
    } catch (...) {
    }
  } catch (...) {
  }
  return ConfigLoadFailure::kFile;
}

}  // namespace suture
