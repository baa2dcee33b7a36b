// The sections' keys as the Markdown table of docs/configuration.md (a unit test keeps the two
// equal).
#include "core/config/config_table.h"

#include <cmath>
#include <cstdio>
#include <string>

#include "core/config/config_messages.h"

namespace suture {

namespace {

using config_text::format_number;

std::string md_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    if (ch == '|') out += '\\';
    out += ch;
  }
  return out;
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

std::string md_default(const BoundConfigKey& b) {
  const ConfigKey& k = *b.key;
  if (k.required) return "**required**";
  if (k.required_if) return "required if `" + b.required_if + "`";
  if (k.default_json) return std::string("`") + k.default_json + "`";
  return "";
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
    s += "| `" + md_escape(b.path) + "` | " + md_type(k) + " | " + md_escape(md_default(b)) +
         " | " + md_escape(md_range(k)) + " | " + md_escape(k.unit) + " | " + md_escape(k.doc) +
         " |\n";
  }
  return s;
}

}  // namespace

std::string config_sections_markdown(const ConfigSection* sections, int count) {
  try {
    return keys_markdown(sections, count);
  } catch (...) {
    return std::string();
  }
}

}  // namespace suture
