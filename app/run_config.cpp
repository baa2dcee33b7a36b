// The run's sections bound into one table (run_config.h).
#include "app/run_config.h"

#include <memory>

namespace suture {

std::vector<ConfigSection> run_config_sections(RunConfig* run) {
  return {
      bind_config_section<Config>("", core_config_rows(), run),
      bind_config_section("/lcm", lcm_config_rows(), run ? &run->lcm : nullptr),
  };
}

std::vector<BoundConfigKey> run_config_keys() {
  const std::vector<ConfigSection> sections = run_config_sections(nullptr);
  return config_section_keys(sections.data(), static_cast<int>(sections.size()));
}

bool parse_config_text(const char* text, const char* file_label, const char* base_dir, RunConfig* out,
                       ConfigErrors* errors) {
  try {
    // Large (the backends' calibrations): on the heap, start-up only.
    auto parsed = std::make_unique<RunConfig>();
    const std::vector<ConfigSection> sections = run_config_sections(parsed.get());
    if (!parse_config_sections(text, file_label, base_dir, sections.data(), static_cast<int>(sections.size()),
                               errors)) {
      return false;
    }
    std::snprintf(parsed->source_file, sizeof parsed->source_file, "%s", file_label ? file_label : "<config>");
    if (out) *out = *parsed;
    return true;
  } catch (...) {
    if (errors) errors->add(std::string(file_label ? file_label : "<config>") + ": internal error: out of memory");
    return false;
  }
}

std::string config_keys_markdown() {
  const std::vector<ConfigSection> sections = run_config_sections(nullptr);
  return config_sections_markdown(sections.data(), static_cast<int>(sections.size()));
}

void print_config_keys_markdown(FILE* stream) {
  const std::string s = config_keys_markdown();
  std::fwrite(s.data(), 1, s.size(), stream);
}

}  // namespace suture
