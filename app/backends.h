// The table of HAL backends by name: the one place that knows every backend. Each entry turns
// the run's configuration into the backend's own configuration and opens it.
#pragma once

#include <string>

#include "app/run_config.h"
#include "hal/hal.h"

namespace suture::app {

struct OpenedBackend {
  hal_handle handle{};
  void* typed = nullptr;  // the backend's own object (e.g. sim::SimBackend*), for tools and tests
};

// Opens the backend the configuration names. false with *error saying which and why.
bool open_backend(const RunConfig& config, OpenedBackend* out, std::string* error);
void close_backend(OpenedBackend& backend);

}  // namespace suture::app
