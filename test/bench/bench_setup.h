// Shared by the benchmarks: the shipped configuration and its arms.
#pragma once

#include <cstdio>
#include <string>

#include "app/config_file.h"
#include "app/run_config.h"
#include "core/robot/arm_set.h"

namespace suture::bench {

// config/default.json and the arms it names; prints why and returns false when either fails.
inline bool load_shipped_arms(RunConfig& config, ArmSet& arms, const char* program) {
  ConfigErrors errors;
  if (!load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors)) {
    errors.print(stderr);
    return false;
  }
  std::string error;
  if (!load_arm_set(config, &arms, &error)) {
    std::fprintf(stderr, "%s: %s\n", program, error.c_str());
    return false;
  }
  return true;
}

}  // namespace suture::bench
