// docs/can.md's table of bus loads per topology, classic CAN and CAN FD, at 200 Hz, 1 kHz and
// 1.5 kHz, as the configuration-time check (compute_bus_loads) computes them: the table in the
// document is regenerated from the code, and this test fails when they differ. Regenerate with
//   SUTURE_UPDATE_DOCS=1 <build>/test/test_can_load_table --gtest_filter=CanLoadTable.DocMatchesCode
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "app/config_file.h"
#include "app/run_config.h"
#include "hal/socketcan/socketcan_backend.h"

using namespace suture;
using namespace suture::can;

namespace {

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

struct Topology {
  const char* name;
  const char* bus[4];   // MTMR, MTML, PSM1, PSM2 interfaces
  const char* io_bus;
  const char* shown;    // the bus whose load the row shows
};

const Topology kTopologies[] = {
    {"all four arms, IO and both trocar sensors on one bus", {"can0", "can0", "can0", "can0"}, "can0", "can0"},
    {"one MTM-PSM pair per bus: MTMR, PSM1, IO, trocar 1", {"can0", "can1", "can0", "can1"}, "can0", "can0"},
    {"the other pair: MTML, PSM2, trocar 2", {"can0", "can1", "can0", "can1"}, "can0", "can1"},
    {"one arm per bus: an MTM with the IO node", {"can0", "can1", "can2", "can3"}, "can0", "can0"},
    {"one arm per bus: a PSM with its trocar sensor", {"can0", "can1", "can2", "can3"}, "can0", "can2"},
};

std::string percent(double load) {
  char text[32];
  std::snprintf(text, sizeof text, load < 10.0 ? "%.1f %%" : "%.0f %%", 100.0 * load);
  return text;
}

bool bus_load(const RunConfig& base, const Topology& t, bool fd, double rate_hz, BusLoad* out) {
  RunConfig c = base;
  for (int a = 0; a < 4; ++a) std::snprintf(c.hal.socketcan.arms[a].interface, kCanInterfaceLength, "%s", t.bus[a]);
  std::snprintf(c.hal.socketcan.io_interface, kCanInterfaceLength, "%s", t.io_bus);
  c.hal.socketcan.frame_format = fd ? CanFrameFormat::kFd : CanFrameFormat::kClassic;
  c.loop.rate_hz = rate_hz;
  CanBackendConfig can;
  std::string error;
  EXPECT_TRUE(can_backend_config_from(c, &can, &error)) << error;
  BusLoad loads[kMaxBuses];
  compute_bus_loads(can, loads);
  for (int b = 0; b < can.bus_count; ++b) {
    if (!std::strcmp(can.bus_interface[b], t.shown)) {
      *out = loads[b];
      return true;
    }
  }
  return false;
}

std::string load_table() {
  RunConfig base;
  ConfigErrors errors;
  EXPECT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/hil_canfd.json", &base, &errors));
  std::string md =
      "| topology | frames | frames / period | load at 200 Hz | load at 1 kHz | load at 1.5 kHz | highest rate at 70 % |\n"
      "|---|---|---|---|---|---|---|\n";
  for (const Topology& t : kTopologies) {
    for (bool fd : {false, true}) {
      BusLoad at200, at1000, at1500;
      EXPECT_TRUE(bus_load(base, t, fd, 200, &at200) && bus_load(base, t, fd, 1000, &at1000) &&
                  bus_load(base, t, fd, 1500, &at1500));
      char row[400];
      std::snprintf(row, sizeof row, "| %s | %s | %d | %s | %s | %s | %.0f Hz |\n", t.name,
                    fd ? "CAN FD 1/5 Mbit/s, BRS" : "classic 1 Mbit/s", at1000.frames_per_period,
                    percent(at200.load).c_str(), percent(at1000.load).c_str(), percent(at1500.load).c_str(),
                    std::floor(at1000.max_rate_hz));
      md += row;
    }
  }
  return md;
}

}  // namespace

TEST(CanLoadTable, FdFitsOnePairPerBusAtOneKilohertzAndClassicDoesNot) {
  RunConfig base;
  ConfigErrors errors;
  ASSERT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/hil_canfd.json", &base, &errors));
  BusLoad classic, fd;
  ASSERT_TRUE(bus_load(base, kTopologies[1], false, 1000, &classic));
  ASSERT_TRUE(bus_load(base, kTopologies[1], true, 1000, &fd));
  EXPECT_GT(classic.load, 3.0);
  EXPECT_LE(fd.load, kMaxBusLoad);
  EXPECT_GE(fd.max_rate_hz, 1000.0);
}

TEST(CanLoadTable, DocMatchesCode) {
  const std::string path = SUTURE_SOURCE_DIR "/docs/can.md";
  const std::string begin_marker = "<!-- bus-load-table:begin -->\n";
  const std::string end_marker = "<!-- bus-load-table:end -->";
  std::string doc = read_file(path);
  const size_t b = doc.find(begin_marker);
  ASSERT_NE(b, std::string::npos) << path << " has no " << begin_marker;
  const size_t start = b + begin_marker.size();
  const size_t e = doc.find(end_marker, start);
  ASSERT_NE(e, std::string::npos) << path << " has no " << end_marker;
  const std::string expected = load_table();
  const std::string actual = doc.substr(start, e - start);
  const char* update = std::getenv("SUTURE_UPDATE_DOCS");
  if (update && *update == '1' && actual != expected) {
    std::ofstream(path) << doc.substr(0, start) + expected + doc.substr(e);
    return;
  }
  EXPECT_EQ(actual, expected) << path << " is out of date with compute_bus_loads; regenerate with\n"
                              << "  SUTURE_UPDATE_DOCS=1 <build>/test/test_can_load_table --gtest_filter=CanLoadTable.DocMatchesCode";
}
