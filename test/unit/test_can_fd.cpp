// The CAN FD layout: the packed frames' bytes against layouts written out by hand, the FD frame
// length against ISO 11898-1's field list (and a bit-level stuffing simulation), the bus-load
// figures of config/hil_canfd.json against a hand sum, the configuration's refusals, and the
// backend against the drive emulator over socketpairs carrying 16- and 72-byte datagrams.
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "app/config_file.h"
#include "app/run_config.h"
#include "core/loop/control_loop.h"
#include "hal/socketcan/can_port.h"
#include "hal/socketcan/canfd_frames.h"
#include "hal/socketcan/canopen.h"
#include "hal/socketcan/socketcan_backend.h"
#include "sim_hal/can_emulator/drive_emulator.h"
#include "sim_hal/sim_backend.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::can;

namespace {

void expect_fd_bytes(const canfd_frame& f, uint32_t id, int length, std::initializer_list<int> head) {
  EXPECT_EQ(f.can_id, id);
  ASSERT_EQ(f.len, length);
  EXPECT_TRUE(f.flags & CANFD_BRS);
  int i = 0;
  for (int b : head) {
    EXPECT_EQ(f.data[i], b) << "byte " << i << " of frame 0x" << std::hex << id;
    ++i;
  }
  for (; i < length; ++i) EXPECT_EQ(f.data[i], 0) << "padding byte " << i;
}

RunConfig fd_config() {
  RunConfig c;
  ConfigErrors errors;
  EXPECT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/hil_canfd.json", &c, &errors));
  return c;
}

// ---- an independent model of the stuffed part of an FD base frame ----
int dlc_code(int length) {
  const int lengths[] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  for (int k = 0; k < 16; ++k) {
    if (lengths[k] == length) return k;
  }
  return -1;
}
void push(std::vector<int>* bits, uint32_t value, int count) {
  for (int k = count - 1; k >= 0; --k) bits->push_back((value >> k) & 1);
}
// SOF .. end of data (ISO 11898-1:2015, base format): the bits under dynamic stuffing.
std::vector<int> dynamic_bits(uint32_t id, const uint8_t* data, int length) {
  std::vector<int> bits;
  push(&bits, 0, 1);            // SOF (dominant)
  push(&bits, id, 11);
  push(&bits, 0, 1);            // RRS
  push(&bits, 0, 1);            // IDE
  push(&bits, 1, 1);            // FDF
  push(&bits, 0, 1);            // res
  push(&bits, 1, 1);            // BRS
  push(&bits, 0, 1);            // ESI
  push(&bits, static_cast<uint32_t>(dlc_code(length)), 4);
  for (int i = 0; i < length; ++i) push(&bits, data[i], 8);
  return bits;
}
// A stuff bit (the complement) after every five equal bits, counting stuff bits in the runs.
int stuff_bits(const std::vector<int>& bits) {
  int stuffed = 0, run = 0, last = -1;
  for (int b : bits) {
    if (b == last) {
      ++run;
    } else {
      last = b;
      run = 1;
    }
    if (run == 5) {
      ++stuffed;
      last = !b;
      run = 1;
    }
  }
  return stuffed;
}

}  // namespace

// ---- frames ----

TEST(CanFdCodec, LengthsAreTheFdDataLengths) {
  EXPECT_EQ(fd_length_for(0), 0);
  EXPECT_EQ(fd_length_for(8), 8);
  EXPECT_EQ(fd_length_for(9), 12);
  EXPECT_EQ(fd_length_for(14), 16);
  EXPECT_EQ(fd_length_for(28), 32);
  EXPECT_EQ(fd_length_for(56), 64);
  EXPECT_EQ(fd_length_for(64), 64);
  EXPECT_EQ(fd_length_for(65), -1);
}

TEST(CanFdCodec, PackedFeedbackHasTheMapsBytesAndRoundTrips) {
  PackedAxisFeedback in[8];
  in[0].position = -2;         // 24 bits: FE FF FF
  in[0].velocity = 0x1234;
  in[0].current = -300;        // D4 FE
  in[0].status = 0x37;         // operation enabled, voltage
  in[1].position = 0x123456;
  in[1].velocity = -1;
  in[1].current = 0x0102;
  in[1].status = 0x50;
  in[2].position = 9000000;    // past 24 bits: saturates to 0x7FFFFF
  in[3].position = -9000000;   // to -0x7FFFFF = 0x800001
  canfd_frame f = packed_feedback_frame(21, in, 7, true);
  expect_fd_bytes(f, 0x195, 64,
                  {0xFE, 0xFF, 0xFF, 0x34, 0x12, 0xD4, 0xFE, 0x37,  //
                   0x56, 0x34, 0x12, 0xFF, 0xFF, 0x02, 0x01, 0x50,  //
                   0xFF, 0xFF, 0x7F, 0, 0, 0, 0, 0,                  //
                   0x01, 0x00, 0x80, 0, 0, 0, 0, 0});
  PackedAxisFeedback out[8];
  ASSERT_TRUE(decode_packed_feedback(f, 7, out));
  EXPECT_EQ(out[0].position, -2);
  EXPECT_EQ(out[0].velocity, 0x1234);
  EXPECT_EQ(out[0].current, -300);
  EXPECT_EQ(out[0].status, 0x37);
  EXPECT_EQ(out[1].position, 0x123456);
  EXPECT_EQ(out[1].velocity, -1);
  EXPECT_EQ(out[2].position, kFdPositionMax);
  EXPECT_EQ(out[3].position, -kFdPositionMax);
  // An MTM's eight axes fill the frame exactly; the wrong axis count or length is refused.
  f = packed_feedback_frame(1, in, 8, true);
  EXPECT_EQ(f.len, 64);
  EXPECT_TRUE(decode_packed_feedback(f, 8, out));
  f.len = 48;
  EXPECT_FALSE(decode_packed_feedback(f, 7, out));
  f = packed_feedback_frame(1, in, 2, true);
  EXPECT_EQ(f.len, 16);
  EXPECT_FALSE(decode_packed_feedback(f, 3, out));
}

TEST(CanFdCodec, PackedTargetsHaveTheMapsBytesAndRoundTrip) {
  const int16_t current[7] = {1000, -1, 0, 0x7FFF, -32767, 2, 3};
  canfd_frame f = packed_current_targets_frame(1, current, 7, true);
  expect_fd_bytes(f, 0x201, 16, {0xE8, 0x03, 0xFF, 0xFF, 0x00, 0x00, 0xFF, 0x7F, 0x01, 0x80, 0x02, 0x00, 0x03, 0x00});
  int16_t back[7];
  ASSERT_TRUE(decode_packed_current_targets(f, 7, back));
  for (int i = 0; i < 7; ++i) EXPECT_EQ(back[i], current[i]);
  const int32_t position[7] = {0x01020304, -2, 0, 1, 2, 3, -8};
  f = packed_i32_targets_frame(21, position, 7, true);
  expect_fd_bytes(f, 0x215, 32,
                  {0x04, 0x03, 0x02, 0x01, 0xFE, 0xFF, 0xFF, 0xFF, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0,
                   0xF8, 0xFF, 0xFF, 0xFF});
  int32_t values[7];
  ASSERT_TRUE(decode_packed_i32_targets(f, 7, values));
  for (int i = 0; i < 7; ++i) EXPECT_EQ(values[i], position[i]);
  EXPECT_FALSE(decode_packed_i32_targets(f, 6, values));  // 24 bytes, not this frame's 32
}

TEST(CanFdPort, ClassicAndFdFramesKeepTheirFormatOverASocketpair) {
  int sv[2];
  ASSERT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
  PackedAxisFeedback axes[7];
  axes[3].position = 4242;
  WireFrame out[3] = {wire_of(sync_frame()), wire_of(packed_feedback_frame(21, axes, 7, true)),
                      wire_of(heartbeat_frame(21, kNmtOperational))};
  EXPECT_EQ(send_wire_frames(sv[0], out, 3), 3);
  WireFrame in[8];
  ASSERT_EQ(receive_wire_frames(sv[1], in, 8), 3);
  EXPECT_FALSE(in[0].fd);
  EXPECT_TRUE(in[1].fd);
  EXPECT_FALSE(in[2].fd);
  PackedAxisFeedback back[7];
  ASSERT_TRUE(decode_packed_feedback(in[1].frame, 7, back));
  EXPECT_EQ(back[3].position, 4242);
  can_frame hb;
  ASSERT_TRUE(classic_of(in[2], &hb));
  EXPECT_EQ(hb.can_id, 0x715u);
  EXPECT_EQ(hb.can_dlc, 1);
  // A datagram of neither size is counted, not delivered.
  const char junk[30] = {};
  ASSERT_EQ(write(sv[0], junk, sizeof junk), static_cast<ssize_t>(sizeof junk));
  int malformed = 0;
  EXPECT_EQ(receive_wire_frames(sv[1], in, 8, &malformed), 0);
  EXPECT_EQ(malformed, 1);
  close(sv[0]);
  close(sv[1]);
}

// ---- frame length ----

TEST(CanFdBusLoad, FrameBitsAreTheIsoFieldSums) {
  // Hand sums: nominal = SOF..BRS 17 + 4 stuff + CRC delimiter + ACK 2 + EOF 7 + IFS 3 = 34;
  // data = ESI + DLC 4 + 8 L + stuff count 4 + CRC + fixed stuff + (floor((21 + 8 L) / 4) - 4).
  struct Row { int length, data; };
  const Row rows[] = {
      {0, 1 + 4 + 0 + 4 + 17 + 6 + (5 - 4)},       // 33
      {1, 1 + 4 + 8 + 4 + 17 + 6 + (7 - 4)},       // 43
      {4, 1 + 4 + 32 + 4 + 17 + 6 + (13 - 4)},     // 73
      {8, 1 + 4 + 64 + 4 + 17 + 6 + (21 - 4)},     // 113
      {16, 1 + 4 + 128 + 4 + 17 + 6 + (37 - 4)},   // 193
      {20, 1 + 4 + 160 + 4 + 21 + 7 + (45 - 4)},   // 238: CRC-21 from 17 bytes on
      {32, 1 + 4 + 256 + 4 + 21 + 7 + (69 - 4)},   // 358
      {64, 1 + 4 + 512 + 4 + 21 + 7 + (133 - 4)},  // 678
  };
  for (const Row& r : rows) {
    const FdFrameBits bits = worst_case_fd_frame_bits(r.length);
    EXPECT_EQ(bits.nominal, 34) << r.length;
    EXPECT_EQ(bits.data, r.data) << r.length;
  }
  // 64 bytes at 1 Mbit/s nominal and 5 Mbit/s data: 34 us + 678 / 5 us = 169.6 us.
  CanBackendConfig c;
  c.frame_format = CanFrameFormat::kFd;
  c.bitrate_bps = 1000000;
  c.fd_data_bitrate_bps = 5000000;
  EXPECT_NEAR(frame_nominal_bits(c, 64, true), 169.6, 1e-9);
  EXPECT_NEAR(frame_nominal_bits(c, 56, true), 169.6, 1e-9);  // padded to 64
  c.fd_bit_rate_switch = false;
  EXPECT_NEAR(frame_nominal_bits(c, 64, true), 34 + 678, 1e-9);
  EXPECT_NEAR(frame_nominal_bits(c, 8, false), 135, 1e-9);  // a classic frame is a classic frame
}

TEST(CanFdBusLoad, TheStuffBoundHoldsForSimulatedFrames) {
  // The dynamic stuff bits the bound allows: the frame's data bits less its fixed fields.
  auto bound = [](int length) {
    const int crc = length > 16 ? 21 : 17, fixed = length > 16 ? 7 : 6;
    return worst_case_fd_frame_bits(length).data - (1 + 4 + 8 * length + 4 + crc + fixed) + 4;
  };
  std::mt19937 rng(7);
  const int lengths[] = {0, 1, 4, 8, 12, 16, 20, 32, 48, 64};
  for (int length : lengths) {
    int worst_random = 0;
    uint8_t data[64];
    for (int trial = 0; trial < 2000; ++trial) {
      for (int i = 0; i < length; ++i) data[i] = static_cast<uint8_t>(rng() & (trial % 2 ? 0xFF : 0x0F));
      worst_random = std::max(worst_random, stuff_bits(dynamic_bits(rng() & 0x7FF, data, length)));
    }
    EXPECT_LE(worst_random, bound(length)) << length;
    // The adversarial payload: every data bit repeats the last bit on the wire, so a stuff bit
    // follows every four data bits; identifier 0 gives the longest runs in the header.
    std::memset(data, 0, sizeof data);
    const std::vector<int> header = dynamic_bits(0, data, 0);
    std::vector<int> head(header.begin(), header.end() - 4);
    push(&head, static_cast<uint32_t>(dlc_code(length)), 4);
    int last = -1, run = 0;
    for (int b : head) {
      if (b == last) {
        ++run;
      } else {
        last = b;
        run = 1;
      }
      if (run == 5) {
        last = !b;
        run = 1;
      }
    }
    for (int k = 0; k < 8 * length; ++k) {
      const int b = last;
      data[k / 8] = static_cast<uint8_t>(data[k / 8] | (b << (7 - k % 8)));
      if (++run == 5) {
        last = !b;
        run = 1;
      }
    }
    const int adversarial = stuff_bits(dynamic_bits(0, data, length));
    EXPECT_LE(adversarial, bound(length)) << length;
    // The header's fixed FDF and BRS bits break its runs, so a real frame stays 3 short of the bound.
    EXPECT_GE(adversarial, bound(length) - 3) << length << ": the bound is within 3 bits of a real frame";
  }
}

// ---- the bus-load check ----

TEST(CanFdBusLoad, OneMasterSlavePairPerBusFitsAtOneKilohertz) {
  const RunConfig config = fd_config();
  CanBackendConfig can;
  std::string error;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  ASSERT_EQ(can.frame_format, CanFrameFormat::kFd);
  BusLoad loads[kMaxBuses];
  compute_bus_loads(can, loads);
  // vcan0 per 1 ms period, in us at 1 Mbit/s nominal, 5 Mbit/s data: SYNC (classic) 55, MTMR
  // feedback 64 B 34 + 678 / 5, MTMR torques 14 -> 16 B 34 + 193 / 5, PSM1 feedback 56 -> 64 B
  // 34 + 678 / 5, PSM1 positions 28 -> 32 B 34 + 358 / 5, IO 1 B 34 + 43 / 5, trocar 4 B
  // 34 + 73 / 5; 17 classic heartbeats of 65 bits at 10 Hz.
  const double frames0 = 55 + 169.6 + 72.6 + 169.6 + 105.6 + 42.6 + 48.6;
  const double hb = 10.0 / 1000.0;
  EXPECT_NEAR(loads[0].bits_per_period, frames0 + 17 * 65 * hb, 1e-9);
  EXPECT_NEAR(loads[0].load, (frames0 + 17 * 65 * hb) / 1000.0, 1e-12);  // 67.5 %
  EXPECT_EQ(loads[0].frames_per_period, 7);
  const double frames1 = 55 + 169.6 + 72.6 + 169.6 + 105.6 + 48.6;  // MTML, PSM2, trocar 2
  EXPECT_NEAR(loads[1].load, (frames1 + 16 * 65 * hb) / 1000.0, 1e-12);
  EXPECT_LE(loads[0].load, kMaxBusLoad);
  EXPECT_TRUE(check_bus_loads(can, &error)) << error;
  std::printf("[ figures ] CAN FD 1/5 Mbit/s at 1 kHz: vcan0 %.1f %% (max %.0f Hz), vcan1 %.1f %% (max %.0f Hz)\n",
              100 * loads[0].load, loads[0].max_rate_hz, 100 * loads[1].load, loads[1].max_rate_hz);
}

TEST(CanFdBusLoad, OverTheLimitIsRefusedNamingBusKeysAndFigures) {
  RunConfig config = fd_config();
  config.loop.rate_hz = 1500;
  CanBackendConfig can;
  std::string error;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  BusLoad loads[kMaxBuses];
  compute_bus_loads(can, loads);
  EXPECT_FALSE(check_bus_loads(can, &error));
  char expected[160];
  std::snprintf(expected, sizeof expected, "bus vcan0: planned load %.1f %% (7 frames, %.1f us per period worst case, at 1500 Hz on CAN FD 1000/5000 kbit/s with bit-rate switching",
                100.0 * loads[0].load, loads[0].bits_per_period);
  EXPECT_NE(error.find(expected), std::string::npos) << error;
  EXPECT_NE(error.find("/hal/socketcan/fd/data_bitrate_bps"), std::string::npos) << error;
  EXPECT_NE(error.find("/loop/rate_hz (at most 1038 Hz here)"), std::string::npos) << error;
  // Without bit-rate switching the same frames at 1 Mbit/s do not fit 1 kHz either.
  config = fd_config();
  config.hal.socketcan.fd_bit_rate_switch = false;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  EXPECT_FALSE(check_bus_loads(can, &error));
  EXPECT_NE(error.find("without bit-rate switching"), std::string::npos) << error;
}

TEST(CanFdConfig, BadFdSettingsAreNamedWithTheirFigures) {
  // Through the file: the key table takes 500 kbit/s, the backend's check refuses it.
  std::ifstream file(SUTURE_SOURCE_DIR "/config/hil_canfd.json");
  std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  const size_t at = text.find("\"data_bitrate_bps\": 5000000");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, std::strlen("\"data_bitrate_bps\": 5000000"), "\"data_bitrate_bps\": 500000");
  RunConfig config;
  ConfigErrors parse_errors;
  ASSERT_TRUE(parse_config_text(text.c_str(), "run.json", SUTURE_SOURCE_DIR "/config", &config, &parse_errors));
  CanBackendConfig can;
  std::string error;
  EXPECT_FALSE(can_backend_config_from(config, &can, &error));
  EXPECT_NE(error.find("/hal/socketcan/fd/data_bitrate_bps: 500000 bit/s is below the nominal /hal/socketcan/bitrate_bps "
                       "(1000000 bit/s)"),
            std::string::npos)
      << error;
  config = fd_config();
  config.hal.socketcan.arms[2].counts_per_unit[0] = 1e7;  // PSM1 joint 0 over its limit in counts
  EXPECT_FALSE(can_backend_config_from(config, &can, &error));
  EXPECT_NE(error.find("/hal/socketcan/arms/PSM1/counts_per_unit/0: the joint limit"), std::string::npos) << error;
  EXPECT_NE(error.find("past the 24-bit position of the CAN FD feedback (8388607)"), std::string::npos) << error;
  // The classic layout takes the same scaling (32-bit positions).
  config.hal.socketcan.frame_format = CanFrameFormat::kClassic;
  config.loop.rate_hz = 200;
  EXPECT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  // The JSON spelling is checked by the key table.
  const char* bad_json = "{\"hal\": {\"socketcan\": {\"frame_format\": \"xl\", \"fd\": {\"data_bitrate_bps\": 20000000}}}}";
  ConfigErrors errors;
  EXPECT_FALSE(parse_config_text(bad_json, "run.json", "", nullptr, &errors));
  std::string all;
  for (const std::string& m : errors.messages) all += m + "\n";
  EXPECT_NE(all.find("run.json: /hal/socketcan/frame_format: expected one of \"classic\", \"fd\""), std::string::npos) << all;
  EXPECT_NE(all.find("run.json: /hal/socketcan/fd/data_bitrate_bps: 20000000 is out of range"), std::string::npos) << all;
}

// ---- the backend and the emulator on the FD layout ----

namespace {

struct FakeClock {
  std::atomic<int64_t> t{0};
};
int64_t fake_now(void* c) { return static_cast<FakeClock*>(c)->t.load(); }
void fake_sleep_until(void* c, int64_t deadline) {
  auto& t = static_cast<FakeClock*>(c)->t;
  if (t.load() < deadline) t.store(deadline);
}

// The backend on one end of a socketpair per bus, the emulator (its own thread) on the other.
struct FdRig {
  RunConfig config = fd_config();
  CanBackendConfig can;
  sim::SimBackend* sim = nullptr;
  sim::DriveEmulator emulator;
  int backend_fd[kMaxBuses] = {-1, -1, -1, -1};
  int emulator_fd[kMaxBuses] = {-1, -1, -1, -1};
  FakeClock clock;
  std::atomic<bool> stop{false};
  std::thread thread;
  CanBackend* backend = nullptr;
  hal_error error{};

  FdRig() {
    config.sim.world = false;
    std::string text;
    EXPECT_TRUE(can_backend_config_from(config, &can, &text)) << text;
    can.read_wait_ns = 50000000;  // the emulator's thread on a shared machine
  }
  bool open(const std::vector<std::string>& faults = {}) {
    sim::SimBackendConfig sc = sim::sim_backend_config_from(config);
    sc.with_world = false;
    sim = sim::SimBackend::create(sc, &error);
    if (!sim) return false;
    std::string text;
    sim::EmulatorClock ec{&clock, fake_now};
    if (!emulator.init(can, sim, &ec, &text)) return false;
    for (const std::string& f : faults) {
      sim::EmulatorFault fault;
      if (!sim::parse_emulator_fault(f.c_str(), can, &fault, &text) || !emulator.add_fault(fault, &text)) {
        ADD_FAILURE() << text;
        return false;
      }
    }
    for (int b = 0; b < can.bus_count; ++b) {
      int sv[2];
      if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv) != 0) return false;
      const int size = 1 << 20;
      for (int s : sv) {
        setsockopt(s, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
        setsockopt(s, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
      }
      backend_fd[b] = sv[0];
      emulator_fd[b] = sv[1];
    }
    thread = std::thread([this] { emulator.run(emulator_fd, &stop, 0); });
    CanClock cc{&clock, fake_now, fake_sleep_until};
    backend = can_backend_create(can, backend_fd, &cc, &error);
    return backend != nullptr;
  }
  hal_handle handle() const { return hal_handle{&socketcan_hal_methods, as_hal_backend(backend)}; }
  ~FdRig() {
    if (backend) can_backend_destroy(backend);
    stop.store(true, std::memory_order_release);
    if (thread.joinable()) thread.join();
    for (int b = 0; b < kMaxBuses; ++b) {
      if (backend_fd[b] >= 0) close(backend_fd[b]);
      if (emulator_fd[b] >= 0) close(emulator_fd[b]);
    }
    delete sim;
  }
};

struct Hold {
  bool started = false;
  hal_input_frame first{};
};
bool hold_tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  Hold& h = *static_cast<Hold*>(context);
  if (!h.started) {
    h.first = in;
    h.started = true;
  }
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    hal_arm_output& o = out.arm[a];
    o.amplifier_enable = 1;
    const bool master = a == HAL_ARM_MTMR || a == HAL_ARM_MTML;
    o.mode = master ? HAL_MODE_EFFORT : HAL_MODE_POSITION;
    for (int i = 0; i < HAL_MAX_AXES; ++i) {
      o.effort[i] = master ? 1e-4 * (i + 1) : 0.0;  // small torques the MTMs' drives apply
      o.position[i] = h.first.arm[a].position[i];
      o.velocity[i] = 0.0;
    }
  }
  return true;
}

void start_loop(FdRig& rig, Hold* hold, ControlLoop* loop) {
  LoopSettings settings;
  settings.rate_hz = rig.config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = hold;
  callbacks.controller = hold_tick;
  ASSERT_TRUE(loop->start(rig.handle(), settings, callbacks));
}

// The emulator answers in its own thread: its state (sample(), applied()) is read only once it
// has answered every SYNC the backend sent (syncs() is the hand-off).
void settle(FdRig& rig) {
  for (int i = 0; i < 2000 && rig.emulator.syncs() < can_backend_stats(rig.backend).syncs; ++i) usleep(1000);
}

}  // namespace

TEST(CanFdBackend, RunsAtOneKilohertzWithOnePackedFramePerArmAndDirection) {
  FdRig rig;
  ASSERT_TRUE(rig.open()) << rig.error.message;
  Hold hold;
  ControlLoop loop;
  start_loop(rig, &hold, &loop);
  loop.run(5);  // the enable sequence is over
  const CanBackendStats before = can_backend_stats(rig.backend);
  {
    test_support::AllocationScope scope;
    loop.run(50);
    if (test_support::allocation_counting_active()) {
      EXPECT_EQ(scope.allocations(), 0u);
    }
  }
  EXPECT_EQ(loop.faults(), 0u);
  const CanBackendStats& after = can_backend_stats(rig.backend);
  // Per period and bus: SYNC, then one batch; frames: 2 SYNC + 4 packed target frames sent.
  // Received: per period 4 packed feedback frames and 3 IO/trocar PDOs, plus the heartbeats.
  EXPECT_EQ(after.send_calls - before.send_calls, 50u * 2u * 2u);
  EXPECT_EQ(after.frames_sent - before.frames_sent, 50u * (2u + 4u));
  EXPECT_GE(after.frames_received - before.frames_received, 50u * (4u + 3u));
  EXPECT_LT(after.frames_received - before.frames_received, 50u * (4u + 3u) + 2u * 33u);
  EXPECT_EQ(after.stale_axes, 0u);
  settle(rig);
  // What the controller read is the emulator's sample to the bus's resolution, every drive enabled
  // (the packed status byte), and the masters' drives apply the torques the controller sent.
  const hal_input_frame& got = loop.last_input();
  const hal_input_frame& truth = rig.emulator.sample();
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const CanArmSetup& arm = rig.can.arms[a];
    for (int i = 0; i < arm.axis_count; ++i) {
      EXPECT_NEAR(got.arm[a].position[i], truth.arm[a].position[i], 0.51 / arm.counts_per_unit[i]);
      EXPECT_NEAR(got.arm[a].velocity[i], truth.arm[a].velocity[i], 0.51 * arm.velocity_lsb[i]);
      EXPECT_NEAR(got.arm[a].effort[i], truth.arm[a].effort[i], 0.51 * arm.current_lsb_A * arm.torque_per_amp[i]);
      EXPECT_EQ(got.arm[a].axis_status[i], 0u);
      EXPECT_EQ(can_backend_drive_state(rig.backend, a, i), DriveState::kOperationEnabled);
    }
  }
  const hal_output_frame& applied = rig.emulator.applied();
  for (int a : {HAL_ARM_MTMR, HAL_ARM_MTML}) {
    const CanArmSetup& arm = rig.can.arms[a];
    EXPECT_EQ(applied.arm[a].mode, HAL_MODE_EFFORT);
    for (int i = 0; i < 7; ++i) {
      EXPECT_NEAR(applied.arm[a].effort[i], 1e-4 * (i + 1), 0.51 * arm.current_lsb_A * arm.torque_per_amp[i]) << i;
    }
  }
}

struct FdFaultCase {
  const char* fault;
  uint32_t bit;
  const char* message;
};
class CanFdFault : public ::testing::TestWithParam<FdFaultCase> {};

TEST_P(CanFdFault, IsNamedAndEndsInTheSafeState) {
  const FdFaultCase& fc = GetParam();
  FdRig rig;
  ASSERT_TRUE(rig.open({fc.fault})) << rig.error.message;
  Hold hold;
  ControlLoop loop;
  start_loop(rig, &hold, &loop);
  int detected = -1;
  for (int k = 0; k < 600 && detected < 0; ++k) {
    loop.step();
    hal_fault_report report{};
    socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
    if (report.latched) detected = k;
  }
  ASSERT_GE(detected, 0) << fc.fault;
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_TRUE(report.latched & fc.bit) << std::hex << report.latched;
  EXPECT_NE(std::string(report.last_message).find(fc.message), std::string::npos) << report.last_message;
  loop.step();
  settle(rig);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) EXPECT_EQ(rig.emulator.applied().arm[a].mode, HAL_MODE_DISABLED) << fc.fault;
}

// Node 21 is PSM1's first axis: its packed feedback is 0x195.
INSTANTIATE_TEST_SUITE_P(
    PackedFrames, CanFdFault,
    ::testing::Values(FdFaultCase{"drop:PSM1.3@10", HAL_FAULT_COMMUNICATION, "(node 27, vcan0): no feedback PDO for 3 periods"},
                      FdFaultCase{"corrupt:PSM1.3@10", HAL_FAULT_PROTOCOL,
                                  "vcan0: CAN FD frame 0x195 [48]: packed axis feedback of the wrong length"},
                      FdFaultCase{"disable:MTML.5@10", HAL_FAULT_AMPLIFIER,
                                  "MTML axis 5 (node 16, vcan1): left operation enabled (now switch on disabled)"},
                      FdFaultCase{"emcy:MTMR.2@10", HAL_FAULT_AMPLIFIER, "MTMR axis 2 (node 3, vcan0): EMCY 0x2310"}));

TEST(CanFdBackend, AClassicPdoOnTheFdLayoutIsAProtocolError) {
  FdRig rig;
  ASSERT_TRUE(rig.open()) << rig.error.message;
  Hold hold;
  ControlLoop loop;
  start_loop(rig, &hold, &loop);
  loop.run(3);
  AxisFeedback fb;
  const can_frame stray = axis_feedback_frame(22, fb);  // PSM1 axis 1's classic TPDO1
  ASSERT_EQ(send_frames(rig.emulator_fd[0], &stray, 1), 1);
  loop.step();
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_TRUE(report.latched & HAL_FAULT_PROTOCOL);
  EXPECT_NE(std::string(report.last_message).find("vcan0: frame 0x196 [8]: a classic PDO where the CAN FD layout has an FD frame"),
            std::string::npos)
      << report.last_message;
}
