#include "app/backends.h"

#include "hal/fpga/fpga_backend.h"
#include "hal/socketcan/socketcan_backend.h"
#include "sim_hal/sim_backend.h"

namespace suture::app {
namespace {

struct BackendEntry {
  HalBackend id;
  const hal_methods* methods;  // null: not built into this program yet
};

const BackendEntry kBackends[] = {
    {HalBackend::kSim, &sim_hal_methods},
    {HalBackend::kFpga, &fpga_hal_methods},
    {HalBackend::kSocketCan, &socketcan_hal_methods},
};

}  // namespace

bool open_backend(const Config& config, OpenedBackend* out, std::string* error) {
  for (const BackendEntry& entry : kBackends) {
    if (entry.id != config.hal.backend) continue;
    if (!entry.methods) {
      *error = std::string(config.source_file) + ": /hal/backend: backend '" + hal_backend_name(entry.id) +
               "' is not available in this build";
      return false;
    }
    if (entry.methods->version != HAL_INTERFACE_VERSION) {
      *error = std::string("backend '") + entry.methods->name + "' implements HAL interface version " +
               std::to_string(entry.methods->version) + ", this program needs " +
               std::to_string(HAL_INTERFACE_VERSION);
      return false;
    }
    hal_error hal_err{};
    hal_backend* backend = nullptr;
    if (entry.id == HalBackend::kSim) {
      static sim::SimBackendConfig sim_config;
      sim_config = sim::sim_backend_config_from(config);
      sim_config.with_world = config.sim.world;
      if (entry.methods->open(&sim_config, &backend, &hal_err) != 0) {
        *error = std::string("sim backend: ") + hal_err.message;
        return false;
      }
      out->typed = sim::sim_backend(backend);
    } else if (entry.id == HalBackend::kFpga) {
      static fpga::FpgaBackendConfig fpga_config;
      fpga_config = fpga::fpga_backend_config_from(config);
      if (entry.methods->open(&fpga_config, &backend, &hal_err) != 0) {
        *error = std::string("fpga backend: ") + hal_err.message;
        return false;
      }
      out->typed = fpga::fpga_backend(backend);
    } else if (entry.id == HalBackend::kSocketCan) {
      static can::CanBackendConfig can_config;
      if (!can::can_backend_config_from(config, &can_config, error)) return false;
      if (entry.methods->open(&can_config, &backend, &hal_err) != 0) {
        *error = hal_err.message;
        return false;
      }
      out->typed = can::can_backend(backend);
    }
    out->handle = hal_handle{entry.methods, backend};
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
