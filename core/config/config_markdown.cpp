// The sections' keys as the Markdown table of docs/configuration.md (a unit test keeps the two
// equal).
#include "core/config/config_table.h"

#include <cmath>
#include <cstddef>
#include <cstring>
#include <memory>
#include <cstdio>
#include <string>

#include "core/config/config_messages.h"

namespace suture {

namespace {

using config_text::format_number;
using config_text::quoted;

std::string md_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    if (ch == '|') out += '\\';
    out += ch;
  }
  return out;
}

// The default of a row as JSON text, read from the section's default-constructed struct; "" for
// an empty string or path (no default: absent means none).
std::string default_json_of(const ConfigKey& k, void* defaults) {
  const void* field = k.field(defaults);
  switch (k.type) {
    case ConfigType::kBool:
      return *static_cast<const bool*>(field) ? "true" : "false";
    case ConfigType::kInteger:
      return std::to_string(*static_cast<const int*>(field));
    case ConfigType::kNumber:
      return format_number(*static_cast<const double*>(field));
    case ConfigType::kString:
    case ConfigType::kPath: {
      const char* s = static_cast<const char*>(field);
      return *s ? quoted(s) : std::string();
    }
    case ConfigType::kEnum: {
      int32_t value = 0;
      memcpy(&value, field, sizeof value);
      for (int32_t i = 0; k.enum_values[i]; ++i) {
        if (i == value) return quoted(k.enum_values[i]);
      }
      return "?";
    }
    case ConfigType::kNumberArray: {
      const double* x = static_cast<const double*>(field);
      std::string s = "[";
      for (int i = 0; i < k.array_length; ++i) s += (i ? ", " : "") + format_number(x[i]);
      return s + "]";
    }
  }
  return "?";
}

std::string md_type(const ConfigKey& k) {
  switch (k.type) {
    case ConfigType::kBool: return "bool";
    case ConfigType::kInteger: return "integer";
    case ConfigType::kNumber: return "number";
    case ConfigType::kString: return "string";
    case ConfigType::kPath: return "path";
    case ConfigType::kEnum: return "enum";
    case ConfigType::kNumberArray: return "number[" + std::to_string(k.array_length) + "]";
  }
  return "?";
}

std::string md_default(const BoundConfigKey& b, const ConfigSection& section) {
  const ConfigKey& k = *b.key;
  if (k.required) return "**required**";
  if (k.required_if) return "required if `" + b.required_if + "`";
  const std::string json = config_key_default_json(section, k);
  return json.empty() ? std::string() : "`" + json + "`";
}

std::string md_range(const ConfigKey& k) {
  switch (k.type) {
    case ConfigType::kBool:
      return "";
    case ConfigType::kEnum: {
      std::string s;
      for (int i = 0; k.enum_values[i]; ++i) {
        s += std::string(i ? ", " : "") + "`\"" + k.enum_values[i] + "\"`";
      }
      return s;
    }
    case ConfigType::kString:
    case ConfigType::kPath:
      return "length " + format_number(k.min) + " .. " + format_number(k.max);
    default:
      break;
  }
  if (!std::isnan(k.min) && !std::isnan(k.max)) {
    return format_number(k.min) + " .. " + format_number(k.max);
  }
  if (!std::isnan(k.min)) return ">= " + format_number(k.min);
  if (!std::isnan(k.max)) return "<= " + format_number(k.max);
  return "";
}

std::string keys_markdown(const ConfigSection* sections, int section_count) {
  std::string s;
  s += "| Key | Type | Default | Range | Unit | Description |\n";
  s += "|---|---|---|---|---|---|\n";
  for (const BoundConfigKey& b : config_section_keys(sections, section_count)) {
    const ConfigKey& k = *b.key;
    s += "| `" + md_escape(b.path) + "` | " + md_type(k) + " | " + md_escape(md_default(b, sections[b.section])) +
         " | " + md_escape(md_range(k)) + " | " + md_escape(k.unit) + " | " + md_escape(k.doc) +
         " |\n";
  }
  return s;
}

}  // namespace

std::string config_key_default_json(const ConfigSection& section, const ConfigKey& key) {
  const size_t words = (section.size + sizeof(std::max_align_t) - 1) / sizeof(std::max_align_t);
  std::unique_ptr<std::max_align_t[]> storage(new std::max_align_t[words > 0 ? words : 1]);
  section.reset(storage.get());
  return default_json_of(key, storage.get());
}

std::string config_sections_markdown(const ConfigSection* sections, int count) {
  try {
    return keys_markdown(sections, count);
  } catch (...) {
    return std::string();
  }
}

}  // namespace suture
