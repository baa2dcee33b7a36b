// The table of HAL backends by name: the one place that knows every backend. Each row names the
// backend, its methods, its section of the configuration (the keys the table engine binds) and
// how the run's configuration becomes the backend's own.
#pragma once

#include <string>
#include <vector>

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

namespace suture {

// The /hal/backend selector and every backend's section, bound to *run (null: to no struct),
// in the order of the rows (app/run_config.cpp binds them after the core's).
std::vector<ConfigSection> backend_config_sections(RunConfig* run);

}  // namespace suture
