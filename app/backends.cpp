#include "app/backends.h"
#include "app/run_config.h"

#include <cmath>

#include "hal/fpga/fpga_backend.h"
#include "hal/socketcan/socketcan_backend.h"
#include "sim_hal/sim_backend.h"

namespace suture::app {
namespace {

// Each backend's own configuration, filled once at start-up (plain data; open() copies what it
// keeps). Static: a backend configuration is large (the FPGA calibration of four arms).
bool make_sim_config(const RunConfig& config, const void** out, std::string* error) {
  static sim::SimBackendConfig sim_config;
  sim_config = sim::sim_backend_config_from(config);
  sim_config.with_world = config.sim.world;
  *out = &sim_config;
  return true;
}
bool make_fpga_config(const RunConfig& config, const void** out, std::string* error) {
  static fpga::FpgaBackendConfig fpga_config;
  fpga_config = fpga::fpga_backend_config_from(config);
  *out = &fpga_config;
  return true;
}
bool make_socketcan_config(const RunConfig& config, const void** out, std::string* error) {
  static can::CanBackendConfig can_config;
  if (!can::can_backend_config_from(config, &can_config, error)) return false;
  *out = &can_config;
  return true;
}

void* typed_sim(hal_backend* b) { return sim::sim_backend(b); }
void* typed_fpga(hal_backend* b) { return fpga::fpga_backend(b); }
void* typed_socketcan(hal_backend* b) { return can::can_backend(b); }

// One row per backend: where a new backend goes (docs/ARCHITECTURE.md).
struct BackendRow {
  HalBackend id;                   // the /hal/backend value that picks it
  const hal_methods* methods;
  // The backend's own configuration from the run's; false with *error naming the key.
  bool (*make_config)(const RunConfig& config, const void** backend_config, std::string* error);
  void* (*typed)(hal_backend* backend);  // the backend's own object, for tools and tests
};

const BackendRow kBackends[] = {
    {HalBackend::kSim, &sim_hal_methods, make_sim_config, typed_sim},
    {HalBackend::kFpga, &fpga_hal_methods, make_fpga_config, typed_fpga},
    {HalBackend::kSocketCan, &socketcan_hal_methods, make_socketcan_config, typed_socketcan},
};

// What the run asks of the backend that it cannot do: an arm it does not drive, or a loop
// period outside its range. "" when it can.
std::string capability_mismatch(const RunConfig& config, const hal_capabilities& caps) {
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
  for (const BackendRow& row : kBackends) {
    if (row.id != config.hal.backend) continue;
    const char* name = hal_backend_name(row.id);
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
      *error = row.id == HalBackend::kSocketCan ? std::string(hal_err.message)
                                                : std::string(name) + " backend: " + hal_err.message;
      return false;
    }
    if (hal_methods_has(row.methods, HAL_VERSION_OF_CAPABILITIES)) {
      hal_capabilities caps{};
      row.methods->capabilities(backend, &caps);
      const std::string mismatch = capability_mismatch(config, caps);
      if (!mismatch.empty()) {
        row.methods->close(backend);
        *error = std::string(config.source_file) + ": " + mismatch + " (" + name + ")";
        return false;
      }
    }
    out->typed = row.typed(backend);
    out->handle = hal_handle{row.methods, backend};
    return true;
  }
  *error = "unknown HAL backend";
  return false;
}

void close_backend(OpenedBackend& backend) {
  if (backend.handle.methods && backend.handle.backend) backend.handle.methods->close(backend.handle.backend);
  backend = OpenedBackend{};
}

}  // namespace suture::app
