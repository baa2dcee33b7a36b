// libFuzzer target: the configuration parser (core/config parse_config_text), on JSON text as a
// file would hold it. Relative paths resolve against config/ as they would for a shipped file.
#include <cstddef>
#include <cstdint>
#include <string>

#include "app/run_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);  // NUL-terminated for the parser
  suture::RunConfig config;
  suture::ConfigErrors errors;
  const bool ok = suture::parse_config_text(text.c_str(), "fuzz.json", SUTURE_SOURCE_DIR "/config", &config, &errors);
  // A refusal always comes with at least one message.
  if (!ok && errors.empty()) __builtin_trap();
  return 0;
}
