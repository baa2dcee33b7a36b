// Writes the seed corpora of the generated kinds under test/fuzz/corpus/<target>/ (the copied
// kinds, configuration files, URDFs and motion files, come from config/ in test/fuzz/fuzz.mk):
// real LCM messages from the generated encoders, real CAN frames from the frame builders of
// hal/socketcan/canopen.h and the CAN FD ones of canfd_frames.h, healthy and faulty FPGA register snapshots from the shipped
// configuration's board maps, a short LCM log written by liblcm, and authenticated messages
// sealed by msgs/auth.h (with the fuzz target's keyring) plus key files as keygen writes them. Run by `make fuzz-seeds`;
// the output is committed, so that the campaign starts from the same seeds everywhere.
//
//   make_seed_corpus <corpus dir>
#include <lcm/eventlog.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "app/config_file.h"
#include "app/run_config.h"
#include "hal/fpga/fpga_arm_map.h"
#include "hal/fpga/fpga_backend.h"
#include "hal/fpga/fpga_registers.h"
#include "hal/socketcan/canfd_frames.h"
#include "hal/socketcan/canopen.h"
#include "msgs/auth.h"
#include "msgs/lcm_bus.h"
#include "suture_msgs_study_trial_t.h"
#include "test/fuzz/fuzz_auth_keys.h"

using namespace suture;

namespace {

std::string g_root;

void write_seed(const std::string& target, const std::string& name, const std::vector<uint8_t>& bytes) {
  const std::string dir = g_root + "/" + target;
  mkdir(g_root.c_str(), 0755);
  mkdir(dir.c_str(), 0755);
  const std::string path = dir + "/" + name;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) {
    std::fprintf(stderr, "make_seed_corpus: cannot write %s\n", path.c_str());
    std::exit(1);
  }
  std::fclose(f);
}

template <class T>
std::vector<uint8_t> encoded(const T& message) {
  std::vector<uint8_t> bytes(static_cast<size_t>(msgs::MsgTraits<T>::encoded_size(&message)));
  if (msgs::MsgTraits<T>::encode(bytes.data(), 0, static_cast<int>(bytes.size()), &message) < 0) std::exit(1);
  return bytes;
}

// fuzz_lcm_messages: selector byte, expected-arm byte (arm + 1), the message.
template <class T>
void lcm_seed(const char* name, int selector, int arm, const T& message) {
  std::vector<uint8_t> bytes = {static_cast<uint8_t>(selector), static_cast<uint8_t>(arm + 1)};
  const std::vector<uint8_t> body = encoded(message);
  bytes.insert(bytes.end(), body.begin(), body.end());
  write_seed("fuzz_lcm_messages", name, bytes);
}

void identity(double* q) { q[0] = 1.0, q[1] = q[2] = q[3] = 0.0; }

std::vector<std::vector<uint8_t>> lcm_messages() {
  std::vector<std::vector<uint8_t>> log_payloads;
  suture_msgs_joint_state_t js{};
  js.timestamp_ns = 1700000000000000000;
  js.sequence = 41;
  js.arm = 2;
  js.count = 7;
  for (int i = 0; i < 7; ++i) js.position[i] = 0.1 * i, js.velocity[i] = 0.01, js.effort[i] = 0.2;
  lcm_seed("joint_state_psm1", 0, 2, js);
  log_payloads.push_back(encoded(js));

  suture_msgs_pose_t pose{};
  pose.timestamp_ns = js.timestamp_ns;
  pose.arm = 0;
  pose.position[2] = -0.1;
  identity(pose.orientation);
  lcm_seed("pose_mtmr", 1, 0, pose);
  log_payloads.push_back(encoded(pose));

  suture_msgs_wrench_t wrench{};
  wrench.arm = 3;
  wrench.wrench[0] = 1.5;
  wrench.wrench[5] = 0.01;
  lcm_seed("wrench_psm2", 2, 3, wrench);

  suture_msgs_master_state_t ms{};
  ms.timestamp_ns = js.timestamp_ns;
  ms.arm = 1;
  ms.count = 8;
  for (int i = 0; i < 8; ++i) ms.position[i] = 0.05 * i;
  ms.pose_position[0] = -0.18;
  identity(ms.pose_orientation);
  ms.gripper = 0.3;
  ms.hand_wrench[2] = 2.0;
  ms.clutch = 1;
  ms.operator_present = 1;
  lcm_seed("master_state_mtml", 3, 1, ms);
  log_payloads.push_back(encoded(ms));

  suture_msgs_slave_state_t ss{};
  ss.arm = 2;
  ss.count = 7;
  for (int i = 0; i < 7; ++i) ss.position[i] = 0.02 * i;
  ss.tip_position[2] = -0.12;
  identity(ss.tip_orientation);
  ss.needle_valid = 1;
  ss.needle_position[0] = 0.01;
  identity(ss.needle_orientation);
  ss.trocar_valid = 1;
  ss.trocar_force[0] = 0.4;
  lcm_seed("slave_state_psm1", 4, 2, ss);
  log_payloads.push_back(encoded(ss));

  suture_msgs_master_command_t mc{};
  mc.arm = 0;
  mc.mode = 1;
  mc.reference_position[0] = 0.18;
  identity(mc.reference_orientation);
  mc.stiffness = 200.0;
  mc.stiffness_rate = 10.0;
  mc.alpha_peak = 1.0;
  mc.damping = 5.0;
  lcm_seed("master_command_mtmr", 5, 0, mc);
  log_payloads.push_back(encoded(mc));

  suture_msgs_assist_status_t as{};
  as.fsm_state = 2;
  as.paradigm = 1;
  as.password[0] = 'R';
  as.password[1] = 'L';
  as.password_length = 2;
  as.sigma = 0.4;
  as.sigma_f = 0.38;
  as.stiffness = 150.0;
  as.has_stitch = 1;
  identity(as.stitch_orientation);
  lcm_seed("assist_status", 6, -1, as);
  log_payloads.push_back(encoded(as));

  suture_msgs_stitch_t st{};
  st.insertion_point[0] = 0.01;
  st.extraction_point[0] = -0.01;
  identity(st.frame_orientation);
  st.radius = 0.0085;
  st.base_angle = -1.0;
  st.insertion_angle = 0.5;
  st.extraction_angle = 2.6;
  lcm_seed("stitch", 7, -1, st);

  suture_msgs_stitch_metrics_t sm{};
  sm.phase = 1;
  sm.paradigm = 2;
  sm.time_s = 4.2;
  sm.fnt_mean = 0.3;
  sm.fnt_max = 0.9;
  sm.path_rms = 0.001;
  sm.path_max = 0.003;
  sm.samples = 4200;
  sm.success = 1;
  lcm_seed("stitch_metrics", 8, -1, sm);

  suture_msgs_loop_stats_t ls{};
  ls.rate_hz = 1000.0;
  ls.ticks = 10000;
  ls.overruns = 2;
  ls.worst_lateness_ns = 150000;
  ls.last_tick_ns = 80000;
  ls.worst_tick_ns = 300000;
  lcm_seed("loop_stats", 9, -1, ls);
  log_payloads.push_back(encoded(ls));

  suture_msgs_fault_t fault{};
  fault.source = 1;
  fault.arm = 2;
  fault.active = 1;
  const char text[] = "PSM1 axis 2: heartbeat lost";
  fault.text_length = static_cast<int16_t>(sizeof text - 1);
  std::memcpy(fault.text, text, sizeof text - 1);
  lcm_seed("fault_psm1", 10, 2, fault);

  suture_msgs_study_trial_t trial{};
  trial.subject = 3;
  trial.trial = 12;
  trial.paradigm = 1;
  trial.event = 2;
  trial.success = 1;
  trial.value = 5.5;
  const char note[] = "needle displaced in the jaw by 0.25 rad";
  trial.text_length = static_cast<int16_t>(sizeof note - 1);
  std::memcpy(trial.text, note, sizeof note - 1);
  std::vector<uint8_t> bytes = {11, 0};
  std::vector<uint8_t> body(static_cast<size_t>(suture_msgs_study_trial_t_encoded_size(&trial)));
  suture_msgs_study_trial_t_encode(body.data(), 0, static_cast<int>(body.size()), &trial);
  bytes.insert(bytes.end(), body.begin(), body.end());
  write_seed("fuzz_lcm_messages", "study_trial", bytes);
  return log_payloads;
}

// fuzz_can_frames: 13-byte records (can_id LE, can_dlc, 8 data bytes).
void append_frame(std::vector<uint8_t>* out, const can_frame& f) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(f.can_id >> (8 * i)));
  out->push_back(f.can_dlc);
  out->insert(out->end(), f.data, f.data + 8);
}

void can_frames() {
  using namespace suture::can;
  can::SdoMessage download;
  download.kind = SdoKind::kDownloadRequest;
  download.index = kObjProducerHeartbeatTime;
  download.size = 2;
  download.value = 100;
  can::SdoMessage upload_response;
  upload_response.kind = SdoKind::kUploadResponse;
  upload_response.index = kObjDeviceType;
  upload_response.size = 4;
  upload_response.value = kDeviceTypeDrive;
  can::SdoMessage upload_request;
  upload_request.kind = SdoKind::kUploadRequest;
  upload_request.index = kObjModesOfOperation;
  can::SdoMessage download_response;
  download_response.kind = SdoKind::kDownloadResponse;
  download_response.index = kObjCommunicationCyclePeriod;
  can::SdoMessage abort;
  abort.kind = SdoKind::kAbort;
  abort.index = 0x2000;
  abort.value = kSdoAbortNoObject;
  AxisFeedback feedback;
  feedback.position = -123456;
  feedback.velocity = 321;
  feedback.current = -42;
  const struct {
    const char* name;
    can_frame frame;
  } frames[] = {
      {"nmt_start_all", nmt_frame(kNmtStart, 0)},
      {"sync", sync_frame()},
      {"heartbeat_operational", heartbeat_frame(3, kNmtOperational)},
      {"heartbeat_boot", heartbeat_frame(3, kNmtBootUp)},
      {"emcy_overcurrent", emcy_frame(5, 0x2310, 0x03)},
      {"axis_feedback", axis_feedback_frame(2, feedback)},
      {"statusword_enabled", statusword_frame(2, statusword_of(DriveState::kOperationEnabled))},
      {"statusword_fault", statusword_frame(2, statusword_of(DriveState::kFault))},
      {"controlword_enable", controlword_frame(2, kCwEnableOperation)},
      {"target_current", target_current_frame(2, -500)},
      {"target_position", target_position_frame(2, 99999)},
      {"io_clutch_present", io_frame(20, kIoClutch | kIoOperatorPresent)},
      {"trocar", trocar_frame(21, 1200, kTrocarInvalid)},
      {"sdo_download", sdo_request_frame(4, download)},
      {"sdo_upload_request", sdo_request_frame(4, upload_request)},
      {"sdo_upload_response", sdo_response_frame(4, upload_response)},
      {"sdo_download_response", sdo_response_frame(4, download_response)},
      {"sdo_abort", sdo_response_frame(4, abort)},
      {"error_bus_off", bus_off_error_frame()},
      {"error_passive", error_passive_error_frame()},
  };
  std::vector<uint8_t> all;
  for (const auto& f : frames) {
    std::vector<uint8_t> one;
    append_frame(&one, f.frame);
    write_seed("fuzz_can_frames", f.name, one);
    append_frame(&all, f.frame);
  }
  // A drive's start-up as the backend sees it: boot-up, switch on, enable, feedback.
  write_seed("fuzz_can_frames", "all_frames", all);
  std::vector<uint8_t> start_up;
  for (const DriveState s : {DriveState::kSwitchOnDisabled, DriveState::kReadyToSwitchOn, DriveState::kSwitchedOn,
                             DriveState::kOperationEnabled}) {
    append_frame(&start_up, statusword_frame(1, statusword_of(s)));
  }
  for (const uint16_t cw : {uint16_t{kCwShutdown}, uint16_t{kCwSwitchOn}, uint16_t{kCwEnableOperation},
                            uint16_t{kCwQuickStop}, uint16_t{kCwFaultReset}}) {
    append_frame(&start_up, controlword_frame(1, cw));
  }
  write_seed("fuzz_can_frames", "drive_start_up", start_up);
}

// fuzz_canfd_frames: 71-byte records (count i8, can_id LE, len, flags, 64 data bytes).
void append_fd_frame(std::vector<uint8_t>* out, int count, const canfd_frame& f) {
  out->push_back(static_cast<uint8_t>(static_cast<int8_t>(count)));
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(f.can_id >> (8 * i)));
  out->push_back(f.len);
  out->push_back(f.flags);
  out->insert(out->end(), f.data, f.data + CANFD_MAX_DLEN);
}

void canfd_frames() {
  using namespace suture::can;
  // The FD layout of the shipped arms: a PSM's 7 axes (56 bytes, padded to 64), an MTM's 8 (64),
  // a 5-axis arm (40, padded to 48); positions at both ends of the 24-bit field.
  can::PackedAxisFeedback axes[kFdMaxAxes];
  for (int k = 0; k < kFdMaxAxes; ++k) {
    axes[k].position = (k % 2 ? -1 : 1) * 1000 * (k + 1);
    axes[k].velocity = static_cast<int16_t>(-300 * k);
    axes[k].current = static_cast<int16_t>(50 * k - 100);
    axes[k].status = static_cast<uint8_t>(statusword_of(DriveState::kOperationEnabled));
  }
  axes[0].position = kFdPositionMax;
  axes[1].position = -kFdPositionMax;
  const int16_t currents[8] = {-500, 0, 1, 32767, -32768, 12, 300, -7};
  const int32_t positions[7] = {99999, -99999, 0, 2147483647, -2147483647, 1, -1};
  const struct {
    const char* name;
    int count;
    canfd_frame frame;
  } frames[] = {
      {"feedback_psm", 7, packed_feedback_frame(21, axes, 7, true)},
      {"feedback_mtm", 8, packed_feedback_frame(1, axes, 8, true)},
      {"feedback_five_axes", 5, packed_feedback_frame(31, axes, 5, false)},
      {"targets_current_mtm", 8, packed_current_targets_frame(1, currents, 8, true)},
      {"targets_position_psm", 7, packed_i32_targets_frame(21, positions, 7, true)},
      {"io_as_short_fd", 1, make_fd_frame(0x180 + 41, io_frame(41, kIoClutch | kIoOperatorPresent).data, 1, true)},
      {"trocar_as_short_fd", 4, make_fd_frame(0x180 + 42, trocar_frame(42, 1200, kTrocarInvalid).data, 4, true)},
  };
  std::vector<uint8_t> all;
  for (const auto& f : frames) {
    std::vector<uint8_t> one;
    append_fd_frame(&one, f.count, f.frame);
    write_seed("fuzz_canfd_frames", f.name, one);
    append_fd_frame(&all, f.count, f.frame);
  }
  // What the drive emulator's "corrupt" fault sends: the PSM's feedback cut to 48 bytes.
  canfd_frame cut = packed_feedback_frame(21, axes, 7, true);
  cut.len = 48;
  std::vector<uint8_t> corrupt;
  append_fd_frame(&corrupt, 7, cut);
  write_seed("fuzz_canfd_frames", "feedback_psm_cut", corrupt);
  append_fd_frame(&all, 7, cut);
  write_seed("fuzz_canfd_frames", "all_frames", all);
}

// fuzz_fpga_snapshot: [arm byte], then per snapshot [command byte][clock u64 LE][boards 0-7,
// 0x68 bytes each].
void put32(std::vector<uint8_t>* out, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*out)[at + i] = static_cast<uint8_t>(v >> (8 * i));
}

void fpga_snapshots(const RunConfig& config) {
  using namespace suture::fpga;
  const fpga::FpgaBackendConfig backend_config = fpga_backend_config_from(config);
  fpga::FpgaArms arms;
  std::string error;
  if (!build_fpga_arms(backend_config, &arms, &error)) {
    std::fprintf(stderr, "make_seed_corpus: %s\n", error.c_str());
    std::exit(1);
  }
  constexpr uint32_t kSide = kRegAux1 + 4;
  constexpr size_t kSnapshot = 1 + 8 + 8 * kSide;
  // faulty: 0 healthy; 1 an amplifier fault on board 4 slot 1 (PSM1); 2 the encoder of MTMR
  // axis 0 jumps. Healthy reads for every arm, each fault on the arm it concerns.
  const struct {
    int arm, faulty;
    const char* name;
  } seeds[] = {{HAL_ARM_MTMR, 0, "mtmr_healthy"}, {HAL_ARM_MTML, 0, "mtml_healthy"},
               {HAL_ARM_PSM1, 0, "psm1_healthy"}, {HAL_ARM_PSM2, 0, "psm2_healthy"},
               {HAL_ARM_PSM1, 1, "psm1_amplifier_fault"}, {HAL_ARM_MTMR, 2, "mtmr_encoder_jump"}};
  for (const auto& seed_kind : seeds) {
    const int faulty = seed_kind.faulty;
    std::vector<uint8_t> seed = {static_cast<uint8_t>(seed_kind.arm)};
    for (int n = 0; n < 3; ++n) {
      std::vector<uint8_t> s(kSnapshot, 0);
      s[0] = static_cast<uint8_t>(0x80 | HAL_MODE_HOLD);
      const uint64_t clock = 1000000ull * static_cast<uint64_t>(n + 1);
      put32(&s, 1, static_cast<uint32_t>(clock));
      put32(&s, 5, static_cast<uint32_t>(clock >> 32));
      for (int b = 0; b < 8; ++b) {
        const size_t base = 9 + static_cast<size_t>(b) * kSide;
        put32(&s, base + kRegBoardId, board_id_word(b));
        put32(&s, base + kRegFirmware, firmware_word(kFirmwareMajor, 0));
        uint32_t status = kStatusPowerGood | kStatusSafetyRelay | 0xFu << kStatusAmpEnabledShift;
        if (faulty == 1 && b == 4) status |= 1u << (kStatusAmpFaultShift + 1);
        put32(&s, base + kRegStatus, status);
        put32(&s, base + kRegDigitalIn, b == config.hal.fpga.console_board ? kDinHeadSensor | kDinClutch : 0);
        put32(&s, base + kRegTimeLo, static_cast<uint32_t>(clock));
        put32(&s, base + kRegTimeHi, static_cast<uint32_t>(clock >> 32));
        put32(&s, base + kRegWatchdogStatus, kWatchdogArmed | static_cast<uint32_t>(n) << kWatchdogLastKickShift);
        put32(&s, base + kRegAuxStatus, kAuxValid);
        put32(&s, base + kRegAux0, encode_aux_force(0.25));
        put32(&s, base + kRegAux1, encode_aux_force(-0.1));
      }
      for (int a = 0; a < HAL_ARM_COUNT; ++a) {
        const ArmMap& m = arms.map[a];
        for (int i = 0; i < m.axes; ++i) {
          const double q = 0.1 + (faulty == 2 && a == HAL_ARM_MTMR && i == 0 && n == 2 ? 1.0 : 0.0);
          const size_t base = 9 + static_cast<size_t>(m.board_of(i)) * kSide;
          const int slot = ArmMap::slot_of(i);
          put32(&s, base + axis_register(slot, kAxisEncoderPosition), encode_encoder(q, m.encoder_cpu[i]));
          put32(&s, base + axis_register(slot, kAxisEncoderVelocity), encode_velocity(0.01, m.encoder_cpu[i]));
          put32(&s, base + axis_register(slot, kAxisCurrentFeedback), encode_current(0.2, m.dac_cpa[i]));
          put32(&s, base + axis_register(slot, kAxisPotentiometer), encode_pot(0.1, m.pot_cpu[i], m.pot_offset[i]));
        }
      }
      seed.insert(seed.end(), s.begin(), s.end());
    }
    write_seed("fuzz_fpga_snapshot", seed_kind.name, seed);
  }
}

// fuzz_lcm_log: a short log as lcm-logger writes it (liblcm's writer), real messages on real
// channels, and the same log cut inside its last event.
void lcm_log(const std::vector<std::vector<uint8_t>>& payloads) {
  const char* channels[] = {"PSM1/measured_js", "MTMR/measured_cp", "MTML/state", "PSM1/state",
                            "MTMR/servo_cf", "assist/status", "loop/stats"};
  const std::string path = g_root + "/fuzz_lcm_log/short.lcmlog";
  mkdir((g_root + "/fuzz_lcm_log").c_str(), 0755);
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "w");
  if (!log) std::exit(1);
  for (size_t k = 0; k < payloads.size(); ++k) {
    std::string channel = channels[k % (sizeof channels / sizeof channels[0])];
    lcm_eventlog_event_t e{};
    e.timestamp = 1700000000000000 + 1000 * static_cast<int64_t>(k);
    e.channellen = static_cast<int32_t>(channel.size());
    e.datalen = static_cast<int32_t>(payloads[k].size());
    e.channel = &channel[0];
    e.data = const_cast<uint8_t*>(payloads[k].data());
    if (lcm_eventlog_write_event(log, &e) != 0) std::exit(1);
  }
  lcm_eventlog_destroy(log);
  std::FILE* f = std::fopen(path.c_str(), "rb");
  std::vector<uint8_t> bytes;
  for (int c; (c = std::fgetc(f)) != EOF;) bytes.push_back(static_cast<uint8_t>(c));
  std::fclose(f);
  bytes.resize(bytes.size() - 20);
  write_seed("fuzz_lcm_log", "truncated.lcmlog", bytes);
}

// fuzz_auth_envelope: mode byte 0 + a received message; 1 + counter, timestamp offset, flip
// selector and a payload to seal; 2 + a key file. The received ones are a real MTMR/state
// sealed as the target's receiver expects it, and the same message broken one way per seed.
void auth_envelope() {
  suture_msgs_master_state_t ms{};
  ms.timestamp_ns = fuzz::kAuthNowNs;
  ms.sequence = 7;
  ms.arm = 0;
  ms.count = 8;
  for (int i = 0; i < 8; ++i) ms.position[i] = 0.05 * i;
  ms.pose_position[0] = 0.18;
  identity(ms.pose_orientation);
  ms.operator_present = 1;
  const std::vector<uint8_t> payload = encoded(ms);
  const int64_t fingerprint = msgs::MsgTraits<suture_msgs_master_state_t>::fingerprint();
  const msgs::Keyring& ring = fuzz::auth_test_ring();
  struct Received {
    const char* name;
    const msgs::AuthKey* key;
    const char* channel;
    uint32_t sender;
    int64_t age_ns;
    bool flip_mac;
    bool sealed;
  } received[] = {
      {"sealed", ring.signing(), fuzz::kAuthChannel, msgs::kSenderMaster, 0, false, true},
      {"sealed_previous_key", ring.find(fuzz::kAuthPreviousKeyId), fuzz::kAuthChannel, msgs::kSenderMaster, 0, false,
       true},
      {"unsigned", nullptr, nullptr, 0, 0, false, false},
      {"bad_mac", ring.signing(), fuzz::kAuthChannel, msgs::kSenderMaster, 0, true, true},
      {"other_channel", ring.signing(), "MTML/state", msgs::kSenderMaster, 0, false, true},
      {"wrong_sender", ring.signing(), fuzz::kAuthChannel, msgs::kSenderSlave, 0, false, true},
      {"expired", ring.signing(), fuzz::kAuthChannel, msgs::kSenderMaster, 1000000000, false, true},
  };
  for (const Received& r : received) {
    std::vector<uint8_t> bytes = {0};
    bytes.insert(bytes.end(), payload.begin(), payload.end());
    if (r.sealed) {
      msgs::Envelope e;
      e.sender_id = r.sender;
      e.counter = 1000;
      e.timestamp_ns = fuzz::kAuthNowNs - r.age_ns;
      bytes.resize(bytes.size() + msgs::kEnvelopeBytes);
      msgs::seal(*r.key, r.channel, fingerprint, e, bytes.data() + 1, static_cast<int>(payload.size()),
                 bytes.data() + 1 + payload.size());
      if (r.flip_mac) bytes.back() ^= 0x01;
    }
    write_seed("fuzz_auth_envelope", std::string("received_") + r.name, bytes);
  }
  // Mode 1: counter 1000, timestamp field 50 ms (the target subtracts 50 ms: the receiver's own
  // time), flip selector 0.
  std::vector<uint8_t> to_seal = {1, 0, 0, 0, 0, 0, 0, 0x03, 0xe8, 0, 0, 0, 0, 0x02, 0xfa, 0xf0, 0x80, 0};
  to_seal.insert(to_seal.end(), payload.begin(), payload.end());
  write_seed("fuzz_auth_envelope", "seal_master_state", to_seal);
  // Mode 2: the key file of the rotated keyring, as suture keygen --rotate writes it.
  const std::string text = msgs::format_keyring(ring);
  std::vector<uint8_t> key_file = {2};
  key_file.insert(key_file.end(), text.begin(), text.end());
  write_seed("fuzz_auth_envelope", "key_file_rotated", key_file);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seed_corpus <corpus dir>\n");
    return 2;
  }
  g_root = argv[1];
  RunConfig config;
  ConfigErrors errors;
  if (!load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  lcm_log(lcm_messages());
  can_frames();
  canfd_frames();
  fpga_snapshots(config);
  auth_envelope();
  return 0;
}
