// The whole configuration of a run: the core's Config (core/config/config.h) and the sections
// that belong to the layers above it, each defined next to its code. One file configures them
// all: the table engine (core/config/config_table.h) binds every section in one pass, so an
// unknown key anywhere is reported with the file, its line and the key, and docs/configuration.md
// lists every key (generated from these sections; test_config compares).
//
// RunConfig is a Config: code that needs only the core's part takes a `const Config&`.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "core/config/config.h"
#include "msgs/lcm_config.h"

namespace suture {

struct RunConfig : Config {
  LcmConfig lcm;  // /lcm (msgs/lcm_config.h)
};

// The run's sections in the order of the documentation, bound to *run (null: to no struct, for
// the documentation and the key list).
std::vector<ConfigSection> run_config_sections(RunConfig* run);

// Every key of a run, full paths, in the order of the documentation.
std::vector<BoundConfigKey> run_config_keys();

// Validates JSON text and fills *out (the file itself is read by app/config_file.h's
// load_config). `file_label` names the source in messages; `base_dir` is the directory relative
// paths resolve against (null or "" leaves them as written). Returns true and fills *out on
// success. On failure returns false, leaves *out untouched and appends every error (see
// kConfigMessagesPerKind) to *errors. `out` and `errors` may be null. Never throws.
bool parse_config_text(const char* text, const char* file_label, const char* base_dir, RunConfig* out,
                       ConfigErrors* errors);

// The key table of docs/configuration.md, followed by a newline.
std::string config_keys_markdown();
void print_config_keys_markdown(FILE* stream);

}  // namespace suture
