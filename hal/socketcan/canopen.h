// The CANopen subset the SocketCAN backend and the drive emulator speak, as pure functions on
// struct can_frame: no socket, no clock, no allocation. Shared by both ends of the bus so the
// frame map exists once (docs/can.md and config/can/suture.dbc describe the same layout).
//
// Frame map (node n, classic CAN, 11-bit identifiers, little-endian payloads):
//   0x000        NMT command           [command u8, node u8] (node 0 = every node)
//   0x080        SYNC                  no data; drives sample on it and apply the latest RPDOs
//   0x080 + n    EMCY                  [error code u16, error register u8, 5 bytes vendor]
//   0x180 + n    TPDO1 axis feedback   [position i32 counts, velocity i16, current i16], on SYNC
//                TPDO1 IO node         [console bits u8], on SYNC
//                TPDO1 trocar node     [force x i16, force y i16], on SYNC; 0x8000 = invalid
//   0x200 + n    RPDO1 axis target     CST [current i16] | CSP [position i32] | CSV [velocity i32]
//   0x280 + n    TPDO2 statusword      [statusword u16], sent on change
//   0x300 + n    RPDO2 controlword     [controlword u16], sent on change
//   0x580 + n    SDO server -> client  expedited only
//   0x600 + n    SDO client -> server
//   0x700 + n    heartbeat / boot-up   [NMT state u8]
// The axis feedback carries position, velocity and current in one 8-byte frame so that one
// feedback frame per axis per period is enough; the CiA 402 statusword travels in its own PDO
// on change (it changes only on state transitions), which is what keeps an MTM-PSM pair at the
// paper's 200 Hz under 70 % of a 1 Mbit/s bus (docs/can.md).
#pragma once

#include <linux/can.h>

#include <cstdint>

namespace suture::can {

// ---- function codes and identifiers -------------------------------------------------------
enum : uint32_t {
  kCobNmt = 0x000,
  kCobSync = 0x080,
  kCobEmcy = 0x080,
  kCobTpdo1 = 0x180,
  kCobRpdo1 = 0x200,
  kCobTpdo2 = 0x280,
  kCobRpdo2 = 0x300,
  kCobSdoTx = 0x580,  // server (node) to client (controller)
  kCobSdoRx = 0x600,  // client to server
  kCobHeartbeat = 0x700,
};
constexpr int kMaxNode = 127;

inline uint32_t cob_id(uint32_t function, int node) { return function + static_cast<uint32_t>(node); }
// Splits an 11-bit identifier into function code and node; node 0 for NMT and SYNC.
inline void split_cob_id(uint32_t id, uint32_t* function, int* node) {
  id &= CAN_SFF_MASK;
  if (id == kCobNmt || id == kCobSync) {
    *function = id;
    *node = 0;
    return;
  }
  *function = id & 0x780u;
  *node = static_cast<int>(id & 0x7Fu);
}

// ---- NMT ----------------------------------------------------------------------------------
enum NmtCommand : uint8_t {
  kNmtStart = 0x01,
  kNmtStop = 0x02,
  kNmtPreOperational = 0x80,
  kNmtResetNode = 0x81,
  kNmtResetCommunication = 0x82,
};
enum NmtState : uint8_t {
  kNmtBootUp = 0x00,
  kNmtStopped = 0x04,
  kNmtOperational = 0x05,
  kNmtPreOp = 0x7F,
};
const char* nmt_state_name(uint8_t state);

// ---- CiA 402 ------------------------------------------------------------------------------
enum Controlword : uint16_t {
  kCwShutdown = 0x0006,        // -> ready to switch on (amplifier off)
  kCwSwitchOn = 0x0007,        // -> switched on
  kCwEnableOperation = 0x000F, // -> operation enabled
  kCwDisableVoltage = 0x0000,  // -> switch on disabled
  kCwQuickStop = 0x0002,
  kCwFaultReset = 0x0080,      // rising edge: fault -> switch on disabled
  kCwHalt = 0x0100,            // bit 8: hold position (the HAL's HOLD)
};

enum class DriveState : uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
};
const char* drive_state_name(DriveState state);
// The state a statusword reports (CiA 402 bit patterns over bits 0-3, 5, 6).
DriveState drive_state_of(uint16_t statusword);
// A statusword for a state (what the emulator sends; voltage-enabled bit set when powered).
uint16_t statusword_of(DriveState state);
// The state a drive in `state` moves to on `controlword` (no internal events).
DriveState drive_transition(DriveState state, uint16_t controlword, uint16_t previous_controlword);

// Modes of operation (object 0x6060).
enum ModeOfOperation : int8_t {
  kModeCsp = 8,   // cyclic synchronous position
  kModeCsv = 9,   // cyclic synchronous velocity
  kModeCst = 10,  // cyclic synchronous torque
};

// Object dictionary entries used at start-up.
enum : uint16_t {
  kObjDeviceType = 0x1000,
  kObjCommunicationCyclePeriod = 0x1006,  // u32, us
  kObjSynchronousWindow = 0x1007,         // u32, us: synchronous PDOs later than this are not sent
  kObjProducerHeartbeatTime = 0x1017,     // u16, ms
  kObjModesOfOperation = 0x6060,          // i8
};
constexpr uint32_t kDeviceTypeDrive = 0x00020192;   // CiA 402 servo drive
constexpr uint32_t kDeviceTypeIo = 0x000F0191;      // CiA 401 digital inputs
constexpr uint32_t kDeviceTypeForce = 0x00040194;   // a measuring device (the trocar sensor)

// ---- frames -------------------------------------------------------------------------------
can_frame make_frame(uint32_t id, const uint8_t* data, int length);
can_frame nmt_frame(NmtCommand command, int node);
can_frame sync_frame();
can_frame heartbeat_frame(int node, uint8_t state);
can_frame emcy_frame(int node, uint16_t error_code, uint8_t error_register);

struct AxisFeedback {
  int32_t position = 0;  // counts
  int16_t velocity = 0;  // velocity_lsb units
  int16_t current = 0;   // current_lsb units
};
can_frame axis_feedback_frame(int node, const AxisFeedback& feedback);
can_frame statusword_frame(int node, uint16_t statusword);
can_frame controlword_frame(int node, uint16_t controlword);
can_frame target_current_frame(int node, int16_t current);
can_frame target_position_frame(int node, int32_t position);
can_frame target_velocity_frame(int node, int32_t velocity);
can_frame io_frame(int node, uint8_t bits);
can_frame trocar_frame(int node, int16_t fx, int16_t fy);
constexpr int16_t kTrocarInvalid = INT16_MIN;

// Decoders: false when the frame's length is not the map's (the frame is then not applied).
bool decode_axis_feedback(const can_frame& f, AxisFeedback* out);
bool decode_u16(const can_frame& f, uint16_t* out);        // statusword, controlword
bool decode_i16(const can_frame& f, int16_t* out);         // target current
bool decode_i32(const can_frame& f, int32_t* out);         // target position or velocity
bool decode_u8(const can_frame& f, uint8_t* out);          // IO bits, heartbeat state
bool decode_trocar(const can_frame& f, int16_t* fx, int16_t* fy);
bool decode_emcy(const can_frame& f, uint16_t* error_code, uint8_t* error_register);
bool decode_nmt(const can_frame& f, uint8_t* command, int* node);

// IO node bits (TPDO1 of the IO node): one per pedal and the head sensor.
enum : uint8_t {
  kIoCoag = 1u << 0,
  kIoClutch = 1u << 1,
  kIoCamera = 1u << 2,
  kIoCameraMinus = 1u << 3,
  kIoCameraPlus = 1u << 4,
  kIoBicoag = 1u << 5,
  kIoOperatorPresent = 1u << 6,
};

// ---- SDO (expedited transfers only) -------------------------------------------------------
enum class SdoKind : uint8_t {
  kDownloadRequest,   // client writes `value` (size bytes) to index/subindex
  kDownloadResponse,
  kUploadRequest,
  kUploadResponse,    // server's value (size bytes)
  kAbort,             // value = abort code
  kInvalid,
};
struct SdoMessage {
  SdoKind kind = SdoKind::kInvalid;
  uint16_t index = 0;
  uint8_t subindex = 0;
  uint8_t size = 0;    // 1, 2 or 4 for expedited data
  uint32_t value = 0;
};
can_frame sdo_request_frame(int node, const SdoMessage& message);   // client -> server
can_frame sdo_response_frame(int node, const SdoMessage& message);  // server -> client
SdoMessage decode_sdo(const can_frame& f, bool from_client);
constexpr uint32_t kSdoAbortNoObject = 0x06020000;
constexpr uint32_t kSdoAbortBadValue = 0x06090030;

// ---- SocketCAN error frames ---------------------------------------------------------------
enum class BusCondition : uint8_t { kOk, kErrorPassive, kBusOff, kOtherError };
// What an error frame (CAN_ERR_FLAG) says; kOk for a data frame.
BusCondition bus_condition_of(const can_frame& f);
can_frame bus_off_error_frame();
can_frame error_passive_error_frame();

// ---- bus load -----------------------------------------------------------------------------
// Bits on the wire of a classic data frame with an 11-bit identifier and `length` data bytes,
// worst-case bit stuffing (Davis et al. 2007): 34 + 8 L bits subject to stuffing, 13 that are
// not (CRC delimiter, ACK, end of frame, interframe space), and floor((34 + 8 L - 1) / 4) stuff
// bits: 55 bits for an empty frame, 135 for 8 bytes.
int worst_case_frame_bits(int length);

}  // namespace suture::can
