#include "app/backends.h"

#include <cmath>

#include "core/config/config_key_rows.h"
#include "hal/fpga/fpga_backend.h"
#include "hal/socketcan/socketcan_backend.h"
#include "sim_hal/sim_backend.h"

namespace suture::app {
namespace {

// Each backend's own configuration, filled once at start-up (plain data; open() copies what it
// keeps). Static: a backend configuration is large (the FPGA calibration of four arms).
bool make_sim_config(const RunConfig& config, const void** out, std::string* error) {
  static sim::SimBackendConfig sim_config;
  sim_config = sim::sim_backend_config_from(config, config.sim);
  sim_config.with_world = config.sim.world;
  *out = &sim_config;
  return true;
}
bool make_fpga_config(const RunConfig& config, const void** out, std::string* error) {
  static fpga::FpgaBackendConfig fpga_config;
  fpga_config = fpga::fpga_backend_config_from(config, config.hal.fpga);
  *out = &fpga_config;
  return true;
}
bool make_socketcan_config(const RunConfig& config, const void** out, std::string* error) {
  static can::CanBackendConfig can_config;
  if (!can::can_backend_config_from(config, config.hal.socketcan, &can_config, error)) return false;
  *out = &can_config;
  return true;
}

// Each backend's section of the file, bound to its struct in the run's configuration.
ConfigSection sim_keys(RunConfig* run) { return bind_config_section("/sim", sim_config_rows(), run ? &run->sim : nullptr); }
ConfigSection fpga_keys(RunConfig* run) {
  return bind_config_section("/hal/fpga", fpga_config_rows(), run ? &run->hal.fpga : nullptr);
}
ConfigSection socketcan_keys(RunConfig* run) {
  return bind_config_section("/hal/socketcan", socketcan_config_rows(), run ? &run->hal.socketcan : nullptr);
}

void* typed_sim(hal_backend* b) { return sim::sim_backend(b); }
void* typed_fpga(hal_backend* b) { return fpga::fpga_backend(b); }
void* typed_socketcan(hal_backend* b) { return can::can_backend(b); }

// One row per backend: where a new backend goes (docs/ARCHITECTURE.md). The order is
// HalBackend's (app/hal_config.h).
struct BackendRow {
  const char* name;                        // the /hal/backend value that picks it
  const hal_methods* methods;
  ConfigSection (*keys)(RunConfig* run);   // its section of the file, bound into *run
  // The backend's own configuration from the run's; false with *error naming the key.
  bool (*make_config)(const RunConfig& config, const void** backend_config, std::string* error);
  void* (*typed)(hal_backend* backend);    // the backend's own object, for tools and tests
};

constexpr BackendRow kBackends[] = {
    {"sim", &sim_hal_methods, sim_keys, make_sim_config, typed_sim},
    {"socketcan", &socketcan_hal_methods, socketcan_keys, make_socketcan_config, typed_socketcan},
    {"fpga", &fpga_hal_methods, fpga_keys, make_fpga_config, typed_fpga},
};
constexpr int kBackendCount = static_cast<int>(sizeof kBackends / sizeof kBackends[0]);
static_assert(kBackendCount == kHalBackendCount, "one HalBackend value per row, in the rows' order");

// /hal/backend's spellings: the rows' names.
constexpr const char* kBackendNames[kBackendCount + 1] = {kBackends[0].name, kBackends[1].name, kBackends[2].name,
                                                          nullptr};

// What the run asks of the backend that it cannot do: an arm it does not drive, or a loop
// period outside its range. "" when it can.
std::string capability_mismatch(const Config& config, const hal_capabilities& caps) {
  for (int a = 0; a < kArmCount; ++a) {
    if (config.arms[a].present && !(caps.arms & (1u << a))) {
      return std::string("/arms/") + arm_name(a) + "/present is true but the backend does not drive " + arm_name(a);
    }
  }
  const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / config.loop.rate_hz));
  if ((caps.min_period_ns > 0 && period_ns < caps.min_period_ns) ||
      (caps.max_period_ns > 0 && period_ns > caps.max_period_ns)) {
    return "/loop/rate_hz: a period of " + std::to_string(period_ns) + " ns is outside the backend's " +
           std::to_string(caps.min_period_ns) + " .. " + std::to_string(caps.max_period_ns) + " ns";
  }
  return std::string();
}

}  // namespace

bool open_backend(const RunConfig& config, OpenedBackend* out, std::string* error) {
  const int index = static_cast<int>(config.hal.backend);
  if (index < 0 || index >= kBackendCount) {
    *error = "unknown HAL backend";
    return false;
  }
  const BackendRow& row = kBackends[index];
  hal_error hal_err{};
  if (hal_methods_check(row.methods, &hal_err) != 0) {
    *error = std::string(config.source_file) + ": /hal/backend: " + hal_err.message;
    return false;
  }
  const void* backend_config = nullptr;
  if (!row.make_config(config, &backend_config, error)) return false;
  hal_backend* backend = nullptr;
  if (row.methods->open(backend_config, &backend, &hal_err) != 0) {
    // The socketcan backend's messages name it already.
    *error = config.hal.backend == HalBackend::kSocketCan ? std::string(hal_err.message)
                                                          : std::string(row.name) + " backend: " + hal_err.message;
    return false;
  }
  if (hal_methods_has(row.methods, HAL_VERSION_OF_CAPABILITIES)) {
    hal_capabilities caps{};
    row.methods->capabilities(backend, &caps);
    const std::string mismatch = capability_mismatch(config, caps);
    if (!mismatch.empty()) {
      row.methods->close(backend);
      *error = std::string(config.source_file) + ": " + mismatch + " (" + row.name + ")";
      return false;
    }
  }
  out->typed = row.typed(backend);
  out->handle = hal_handle{row.methods, backend};
  return true;
}

void close_backend(OpenedBackend& backend) {
  if (backend.handle.methods && backend.handle.backend) backend.handle.methods->close(backend.handle.backend);
  backend = OpenedBackend{};
}

}  // namespace suture::app

namespace suture {
namespace {

using namespace config_rows;

// /hal/backend: a section of its own whose struct is the one enum (value-initialised: kSim), so
// it overlaps no backend's section.
const ConfigKey kSelectorKeys[] = {
    enum_key("/backend", Bind<HalBackend>{[](void* choice) -> void* { return static_cast<HalBackend*>(choice); },
                                          static_cast<int>(sizeof(HalBackend))},
             app::kBackendNames, "Hardware backend: simulated robot, CAN drives, or FPGA register window."),
};

}  // namespace

const char* hal_backend_name(HalBackend backend) {
  const int i = static_cast<int>(backend);
  return i >= 0 && i < app::kBackendCount ? app::kBackends[i].name : "?";
}

std::vector<ConfigSection> backend_config_sections(RunConfig* run) {
  std::vector<ConfigSection> sections;
  sections.push_back(
      bind_config_section("/hal", ConfigRows<HalBackend>{kSelectorKeys, 1}, run ? &run->hal.backend : nullptr));
  for (const app::BackendRow& row : app::kBackends) sections.push_back(row.keys(run));
  return sections;
}

}  // namespace suture
