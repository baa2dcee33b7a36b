// The CANopen codec, the bus-load plan and the socketcan configuration checks, against values
// written out by hand from CiA 301 / CiA 402 and the frame map (not from the encoder itself).
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <string>

#include "app/config_file.h"
#include "app/run_config.h"
#include "hal/socketcan/can_port.h"
#include "hal/socketcan/can_scaling.h"
#include "hal/socketcan/canopen.h"
#include "hal/socketcan/socketcan_backend.h"

using namespace suture;
using namespace suture::can;

namespace {

void expect_bytes(const can_frame& f, uint32_t id, std::initializer_list<int> bytes) {
  EXPECT_EQ(f.can_id, id);
  ASSERT_EQ(f.can_dlc, bytes.size());
  int i = 0;
  for (int b : bytes) {
    EXPECT_EQ(f.data[i], b) << "byte " << i << " of frame 0x" << std::hex << id;
    ++i;
  }
}

RunConfig shipped_config() {
  RunConfig c;
  ConfigErrors errors;
  EXPECT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/hil_can.json", &c, &errors));
  return c;
}

}  // namespace

TEST(CanCodec, FramesHaveTheMapsIdentifiersAndLittleEndianPayloads) {
  expect_bytes(nmt_frame(kNmtStart, 0), 0x000, {0x01, 0x00});
  expect_bytes(nmt_frame(kNmtResetCommunication, 5), 0x000, {0x82, 0x05});
  expect_bytes(sync_frame(), 0x080, {});
  expect_bytes(heartbeat_frame(0x21, kNmtOperational), 0x721, {0x05});
  expect_bytes(emcy_frame(3, 0x2310, 0x03), 0x083, {0x10, 0x23, 0x03, 0, 0, 0, 0, 0});
  AxisFeedback fb;
  fb.position = -2;        // 0xFFFFFFFE
  fb.velocity = 0x1234;
  fb.current = -300;       // 0xFED4
  expect_bytes(axis_feedback_frame(7, fb), 0x187, {0xFE, 0xFF, 0xFF, 0xFF, 0x34, 0x12, 0xD4, 0xFE});
  expect_bytes(statusword_frame(7, 0x0637), 0x287, {0x37, 0x06});
  expect_bytes(controlword_frame(7, 0x000F), 0x307, {0x0F, 0x00});
  expect_bytes(target_current_frame(2, 1000), 0x202, {0xE8, 0x03});
  expect_bytes(target_position_frame(22, 0x01020304), 0x216, {0x04, 0x03, 0x02, 0x01});
  expect_bytes(io_frame(41, kIoCoag | kIoOperatorPresent), 0x1A9, {0x41});
  expect_bytes(trocar_frame(42, -1, kTrocarInvalid), 0x1AA, {0xFF, 0xFF, 0x00, 0x80});
}

TEST(CanCodec, DecodersRefuseTheWrongLength) {
  AxisFeedback fb;
  can_frame f = axis_feedback_frame(1, fb);
  EXPECT_TRUE(decode_axis_feedback(f, &fb));
  f.can_dlc = 7;
  EXPECT_FALSE(decode_axis_feedback(f, &fb));
  uint16_t v = 0;
  f = statusword_frame(1, 0x27);
  EXPECT_TRUE(decode_u16(f, &v));
  EXPECT_EQ(v, 0x27);
  f.can_dlc = 3;
  EXPECT_FALSE(decode_u16(f, &v));
  f.can_id |= CAN_RTR_FLAG;
  f.can_dlc = 2;
  EXPECT_FALSE(decode_u16(f, &v));
}

TEST(CanCodec, SdoExpeditedTransfersMatchCia301) {
  SdoMessage m;
  m.kind = SdoKind::kDownloadRequest;
  m.index = 0x1017;
  m.size = 2;
  m.value = 100;
  // ccs = 1, n = 2 unused bytes, e = 1, s = 1: 0x2B.
  expect_bytes(sdo_request_frame(5, m), 0x605, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00});
  m.index = 0x6060;
  m.size = 1;
  m.value = 10;
  expect_bytes(sdo_request_frame(5, m), 0x605, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00});
  SdoMessage up;
  up.kind = SdoKind::kUploadRequest;
  up.index = 0x1000;
  expect_bytes(sdo_request_frame(5, up), 0x605, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0});
  SdoMessage answer;
  answer.kind = SdoKind::kUploadResponse;
  answer.index = 0x1000;
  answer.size = 4;
  answer.value = kDeviceTypeDrive;
  const can_frame r = sdo_response_frame(5, answer);
  expect_bytes(r, 0x585, {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00});
  const SdoMessage back = decode_sdo(r, false);
  EXPECT_EQ(back.kind, SdoKind::kUploadResponse);
  EXPECT_EQ(back.value, kDeviceTypeDrive);
  const SdoMessage req = decode_sdo(sdo_request_frame(5, m), true);
  EXPECT_EQ(req.kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(req.size, 1);
  EXPECT_EQ(req.value, 10u);
  EXPECT_EQ(req.index, 0x6060);
  SdoMessage abort;
  abort.kind = SdoKind::kAbort;
  abort.index = 0x6060;
  abort.value = kSdoAbortBadValue;
  expect_bytes(sdo_response_frame(5, abort), 0x585, {0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06});
}

TEST(CanCodec, Cia402StatuswordsAndTheEnableSequence) {
  // Bit patterns of CiA 402 table 30, with manufacturer bits set that must not matter.
  EXPECT_EQ(drive_state_of(0x0250), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(drive_state_of(0x0231), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(drive_state_of(0x0233), DriveState::kSwitchedOn);
  EXPECT_EQ(drive_state_of(0x0637), DriveState::kOperationEnabled);
  EXPECT_EQ(drive_state_of(0x0217), DriveState::kQuickStopActive);
  EXPECT_EQ(drive_state_of(0x0218), DriveState::kFault);
  for (int s = 0; s <= static_cast<int>(DriveState::kFault); ++s) {
    EXPECT_EQ(drive_state_of(statusword_of(static_cast<DriveState>(s))), static_cast<DriveState>(s));
  }
  DriveState st = DriveState::kSwitchOnDisabled;
  st = drive_transition(st, kCwShutdown, 0);
  EXPECT_EQ(st, DriveState::kReadyToSwitchOn);
  st = drive_transition(st, kCwSwitchOn, kCwShutdown);
  EXPECT_EQ(st, DriveState::kSwitchedOn);
  st = drive_transition(st, kCwEnableOperation | kCwHalt, kCwSwitchOn);
  EXPECT_EQ(st, DriveState::kOperationEnabled);
  EXPECT_EQ(drive_transition(st, kCwShutdown, kCwEnableOperation), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(drive_transition(st, kCwQuickStop, kCwEnableOperation), DriveState::kQuickStopActive);
  EXPECT_EQ(drive_transition(st, kCwDisableVoltage, kCwEnableOperation), DriveState::kSwitchOnDisabled);
  // A fault leaves only on a rising edge of the fault-reset bit.
  EXPECT_EQ(drive_transition(DriveState::kFault, kCwEnableOperation, 0), DriveState::kFault);
  EXPECT_EQ(drive_transition(DriveState::kFault, kCwFaultReset, 0), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(drive_transition(DriveState::kFault, kCwFaultReset, kCwFaultReset), DriveState::kFault);
}

TEST(CanCodec, ErrorFramesNameTheBusCondition) {
  EXPECT_EQ(bus_condition_of(bus_off_error_frame()), BusCondition::kBusOff);
  EXPECT_EQ(bus_condition_of(error_passive_error_frame()), BusCondition::kErrorPassive);
  EXPECT_EQ(bus_condition_of(sync_frame()), BusCondition::kOk);
}

TEST(CanCodec, WorstCaseFrameBitsAreTheClassicFigures) {
  // platform facts: an 8-byte frame is 111 bits plus stuffing, about 135 worst case.
  EXPECT_EQ(worst_case_frame_bits(8), 135);
  EXPECT_EQ(worst_case_frame_bits(0), 55);
  // 47 + 8 L unstuffed, floor((33 + 8 L) / 4) stuff bits.
  EXPECT_EQ(worst_case_frame_bits(2), 47 + 16 + 12);
  EXPECT_EQ(worst_case_frame_bits(4), 47 + 32 + 16);
}

TEST(CanCodec, ScalingRoundsAndSaturates) {
  EXPECT_EQ(counts_from_position(0.5, 1e6), 500000);
  EXPECT_DOUBLE_EQ(position_from_counts(-250000, 1e6), -0.25);
  EXPECT_EQ(current_from_effort(1.0, 1e-4, 2.0), 5000);   // 1 N m / (0.1 mA * 2 N m/A)
  EXPECT_EQ(current_from_effort(100.0, 1e-4, 2.0), 32767);
  EXPECT_EQ(velocity_raw(-1.0, 5e-4), -2000);
  hal_console c{};
  c.clutch = 1;
  c.bicoag = 1;
  EXPECT_EQ(bits_from_console(c), kIoClutch | kIoBicoag);
  const hal_console back = console_from_bits(kIoClutch | kIoBicoag);
  EXPECT_EQ(back.clutch, 1);
  EXPECT_EQ(back.bicoag, 1);
  EXPECT_EQ(back.coag, 0);
}

TEST(CanPort, BatchesWholeFramesOverASocketpair) {
  int sv[2];
  ASSERT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
  can_frame out[40];
  for (int i = 0; i < 40; ++i) out[i] = target_current_frame(1 + i % 8, static_cast<int16_t>(i));
  EXPECT_EQ(send_frames(sv[0], out, 40), 40);
  EXPECT_EQ(wait_readable(&sv[1], 1, 1000000), 1);
  can_frame in[64];
  EXPECT_EQ(receive_frames(sv[1], in, 64), 40);
  for (int i = 0; i < 40; ++i) EXPECT_EQ(std::memcmp(&in[i], &out[i], sizeof(can_frame)), 0);
  // A datagram that is not a frame is counted and dropped.
  const char junk[3] = {1, 2, 3};
  ASSERT_EQ(write(sv[0], junk, sizeof junk), 3);
  int malformed = 0;
  EXPECT_EQ(receive_frames(sv[1], in, 64, &malformed), 0);
  EXPECT_EQ(malformed, 1);
  EXPECT_EQ(wait_readable(&sv[1], 1, 1000000), 0);
  close(sv[0]);
  close(sv[1]);
}

// ---- bus load ----

TEST(CanBusLoad, ShippedHilConfigurationFitsAndTheFiguresAreTheFrameSum) {
  const RunConfig config = shipped_config();
  CanBackendConfig can;
  std::string error;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  ASSERT_EQ(can.bus_count, 2);
  BusLoad loads[kMaxBuses];
  compute_bus_loads(can, loads);
  // vcan0: MTMR (8 feedback of 8 bytes, 7 torque targets of 2 bytes), PSM1 (7 feedback, 7 position
  // targets of 4 bytes), the IO node (1 byte), PSM1's trocar sensor (4 bytes), SYNC; plus one
  // 1-byte heartbeat per node per heartbeat period.
  const double hb = (1000.0 / can.heartbeat_period_ms) / can.rate_hz;
  const double bits0 = 55 + 15 * 135 + 7 * 75 + 7 * 95 + 65 + 95 + (8 + 7 + 1 + 1) * hb * 65;
  EXPECT_NEAR(loads[0].bits_per_period, bits0, 1e-9);
  EXPECT_NEAR(loads[0].load, bits0 * can.rate_hz / 1e6, 1e-12);
  EXPECT_EQ(loads[0].frames_per_period, 1 + 15 + 14 + 2);
  EXPECT_LT(loads[0].load, kMaxBusLoad);
  EXPECT_LT(loads[1].load, loads[0].load);  // no IO node there
  EXPECT_TRUE(check_bus_loads(can, &error)) << error;
}

TEST(CanBusLoad, OneBusForEveryArmAtOneKilohertzIsRefusedNamingBusAndLoad) {
  RunConfig config = shipped_config();
  for (int a = 0; a < kArmCount; ++a) std::strcpy(config.hal.socketcan.arms[a].interface, "can7");
  std::strcpy(config.hal.socketcan.io_interface, "can7");
  config.loop.rate_hz = 1000;
  CanBackendConfig can;
  std::string error;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  EXPECT_FALSE(check_bus_loads(can, &error));
  BusLoad loads[kMaxBuses];
  compute_bus_loads(can, loads);
  char expected[64];
  std::snprintf(expected, sizeof expected, "bus can7: planned load %.1f %%", 100.0 * loads[0].load);
  EXPECT_NE(error.find(expected), std::string::npos) << error;
  EXPECT_GT(loads[0].load, 4.0);  // about 60 frames of ~100 bits at 1 kHz on 1 Mbit/s
  EXPECT_NE(error.find("over the 70 % limit"), std::string::npos) << error;
  // The paper's 200 Hz with one MTM-PSM pair a bus fits; the same pair at 300 Hz does not.
  config = shipped_config();
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  EXPECT_TRUE(check_bus_loads(can, &error)) << error;
  config.loop.rate_hz = 300;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  EXPECT_FALSE(check_bus_loads(can, &error));
  EXPECT_NE(error.find("bus vcan0"), std::string::npos) << error;
}

// ---- configuration messages ----

TEST(CanConfig, ClashingNodeIdsAreNamed) {
  RunConfig config = shipped_config();
  config.hal.socketcan.arms[2].first_node = 5;  // PSM1 onto MTMR's 5..8, same bus
  CanBackendConfig can;
  std::string error;
  EXPECT_FALSE(can_backend_config_from(config, &can, &error));
  EXPECT_NE(error.find("/hal/socketcan/arms/PSM1/first_node (axis 0): node id 5 on vcan0 is taken already (by MTMR axis 4)"),
            std::string::npos)
      << error;
  config = shipped_config();
  config.hal.socketcan.arms[0].first_node = 125;  // 125..132
  EXPECT_FALSE(can_backend_config_from(config, &can, &error));
  EXPECT_NE(error.find("/hal/socketcan/arms/MTMR/first_node (axis 3): node id 128 is outside 1..127"), std::string::npos)
      << error;
}

TEST(CanConfig, ScalingThatOverflowsSixteenBitsIsNamed) {
  RunConfig config = shipped_config();
  config.hal.socketcan.arms[3].torque_per_amp[2] = 0.1;  // 9.878 N over 1e-5 N a step
  CanBackendConfig can;
  std::string error;
  EXPECT_FALSE(can_backend_config_from(config, &can, &error));
  EXPECT_NE(error.find("/hal/socketcan/arms/PSM2: axis 2 effort limit 9.878 needs 987800 current steps"),
            std::string::npos)
      << error;
  config = shipped_config();
  config.hal.socketcan.heartbeat_timeout_ms = config.hal.socketcan.heartbeat_period_ms;
  EXPECT_FALSE(can_backend_config_from(config, &can, &error));
  EXPECT_NE(error.find("/hal/socketcan/heartbeat_timeout_ms"), std::string::npos) << error;
}

TEST(CanConfig, JsonKeysAreValidatedByTheTable) {
  const char* text =
      "{\"hal\": {\"backend\": \"socketcan\", \"socketcan\": {\"slave_mode\": \"torque\", \"io\": {\"node\": 200},"
      " \"arms\": {\"PSM1\": {\"counts_per_unit\": [1, 2]}}}}, \"arms\": {\"MTMR\": {\"present\": false},"
      " \"MTML\": {\"present\": false}, \"PSM1\": {\"present\": false}, \"PSM2\": {\"present\": false}}}";
  ConfigErrors errors;
  EXPECT_FALSE(parse_config_text(text, "run.json", "", nullptr, &errors));
  std::string all;
  for (const std::string& m : errors.messages) all += m + "\n";
  EXPECT_NE(all.find("run.json: /hal/socketcan/slave_mode: expected one of \"position\", \"velocity\", got string \"torque\""),
            std::string::npos)
      << all;
  EXPECT_NE(all.find("run.json: /hal/socketcan/io/node: 200 is out of range"), std::string::npos) << all;
  EXPECT_NE(all.find("run.json: /hal/socketcan/arms/PSM1/counts_per_unit: expected an array of 8 numbers"),
            std::string::npos)
      << all;
}
