// From the run's configuration (/assist/...) to the assist controller's settings. Start-up only.
#pragma once

#include <string>

#include "core/assist/assist_controller.h"
#include "core/config/config.h"

namespace suture {

// false with *error (naming the key) when the values are inconsistent, e.g. passwords that are
// prefixes of each other.
bool assist_settings_from(const Config& config, AssistSettings* settings, std::string* error);

}  // namespace suture
