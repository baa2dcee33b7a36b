// The rows of /loop/realtime (realtime_config.h).
#include "app/realtime_config.h"

#include "core/config/config_key_rows.h"

namespace suture {
namespace {

using namespace config_rows;
#define BIND(T, member) BIND_IN(RealtimeConfig, T, member)

const ConfigKey kKeys[] = {
    bool_key("/enabled", BIND(bool, enabled),
             "Run the loop thread with SCHED_FIFO (needs the privilege)."),
    int_key("/priority", BIND(int, priority), 1, 99, "",
            "SCHED_FIFO priority of the loop thread when realtime is enabled."),
    int_key("/cpu", BIND(int, cpu), -1, 255, "",
            "CPU the loop thread is pinned to; -1 = no affinity."),
    bool_key("/lock_memory", BIND(bool, lock_memory),
             "Lock all memory (mlockall) before the loop starts, when realtime is enabled."),
};

#undef BIND

}  // namespace

ConfigRows<RealtimeConfig> realtime_config_rows() {
  return ConfigRows<RealtimeConfig>{kKeys, static_cast<int>(sizeof kKeys / sizeof kKeys[0])};
}

}  // namespace suture
