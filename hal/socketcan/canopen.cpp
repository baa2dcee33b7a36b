#include "hal/socketcan/canopen.h"

#include <linux/can/error.h>

#include <cstring>

namespace suture::can {
namespace {

void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}
void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t get_u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) | (static_cast<uint32_t>(p[2]) << 16) |
         (static_cast<uint32_t>(p[3]) << 24);
}

bool is_data_frame(const can_frame& f) { return !(f.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG)); }

}  // namespace

const char* nmt_state_name(uint8_t state) {
  switch (state) {
    case kNmtBootUp: return "boot-up";
    case kNmtStopped: return "stopped";
    case kNmtOperational: return "operational";
    case kNmtPreOp: return "pre-operational";
    default: return "unknown";
  }
}

const char* drive_state_name(DriveState state) {
  switch (state) {
    case DriveState::kNotReadyToSwitchOn: return "not ready to switch on";
    case DriveState::kSwitchOnDisabled: return "switch on disabled";
    case DriveState::kReadyToSwitchOn: return "ready to switch on";
    case DriveState::kSwitchedOn: return "switched on";
    case DriveState::kOperationEnabled: return "operation enabled";
    case DriveState::kQuickStopActive: return "quick stop active";
    case DriveState::kFaultReactionActive: return "fault reaction active";
    case DriveState::kFault: return "fault";
  }
  return "?";
}

DriveState drive_state_of(uint16_t sw) {
  // CiA 402 table: mask 0x4F for the first two and the fault states, 0x6F for the others.
  if ((sw & 0x4F) == 0x00) return DriveState::kNotReadyToSwitchOn;
  if ((sw & 0x4F) == 0x40) return DriveState::kSwitchOnDisabled;
  if ((sw & 0x6F) == 0x21) return DriveState::kReadyToSwitchOn;
  if ((sw & 0x6F) == 0x23) return DriveState::kSwitchedOn;
  if ((sw & 0x6F) == 0x27) return DriveState::kOperationEnabled;
  if ((sw & 0x6F) == 0x07) return DriveState::kQuickStopActive;
  if ((sw & 0x4F) == 0x0F) return DriveState::kFaultReactionActive;
  if ((sw & 0x4F) == 0x08) return DriveState::kFault;
  return DriveState::kNotReadyToSwitchOn;
}

uint16_t statusword_of(DriveState state) {
  const uint16_t voltage = 0x0010;
  switch (state) {
    case DriveState::kNotReadyToSwitchOn: return 0x0000;
    case DriveState::kSwitchOnDisabled: return 0x0040 | voltage;
    case DriveState::kReadyToSwitchOn: return 0x0021 | voltage;
    case DriveState::kSwitchedOn: return 0x0023 | voltage;
    case DriveState::kOperationEnabled: return 0x0027 | voltage;
    case DriveState::kQuickStopActive: return 0x0007 | voltage;
    case DriveState::kFaultReactionActive: return 0x000F | voltage;
    case DriveState::kFault: return 0x0008 | voltage;
  }
  return 0;
}

DriveState drive_transition(DriveState state, uint16_t cw, uint16_t previous) {
  const bool fault_reset_edge = (cw & kCwFaultReset) && !(previous & kCwFaultReset);
  if (state == DriveState::kFault || state == DriveState::kFaultReactionActive) {
    return fault_reset_edge && state == DriveState::kFault ? DriveState::kSwitchOnDisabled : state;
  }
  if (state == DriveState::kNotReadyToSwitchOn) return state;
  // Command decoding over bits 0-3 and 7 (CiA 402 table 26).
  const uint16_t c = cw & 0x8F;
  const bool disable_voltage = (c & 0x02) == 0;
  const bool quick_stop = (c & 0x06) == 0x02;
  const bool shutdown = (c & 0x87) == 0x06;
  const bool switch_on = (c & 0x8F) == 0x07;
  const bool enable = (c & 0x8F) == 0x0F;
  switch (state) {
    case DriveState::kSwitchOnDisabled:
      return shutdown ? DriveState::kReadyToSwitchOn : state;
    case DriveState::kReadyToSwitchOn:
      if (disable_voltage || quick_stop) return DriveState::kSwitchOnDisabled;
      if (switch_on) return DriveState::kSwitchedOn;
      if (enable) return DriveState::kOperationEnabled;  // 3 + 4 in one step, as drives allow
      return state;
    case DriveState::kSwitchedOn:
      if (disable_voltage || quick_stop) return DriveState::kSwitchOnDisabled;
      if (shutdown) return DriveState::kReadyToSwitchOn;
      if (enable) return DriveState::kOperationEnabled;
      return state;
    case DriveState::kOperationEnabled:
      if (disable_voltage) return DriveState::kSwitchOnDisabled;
      if (quick_stop) return DriveState::kQuickStopActive;
      if (shutdown) return DriveState::kReadyToSwitchOn;
      if (switch_on) return DriveState::kSwitchedOn;
      return state;
    case DriveState::kQuickStopActive:
      if (disable_voltage) return DriveState::kSwitchOnDisabled;
      if (enable) return DriveState::kOperationEnabled;
      return state;
    default:
      return state;
  }
}

can_frame make_frame(uint32_t id, const uint8_t* data, int length) {
  can_frame f;
  std::memset(&f, 0, sizeof f);
  f.can_id = id & CAN_SFF_MASK;
  f.can_dlc = static_cast<uint8_t>(length);
  if (length > 0) std::memcpy(f.data, data, static_cast<size_t>(length));
  return f;
}

can_frame nmt_frame(NmtCommand command, int node) {
  const uint8_t d[2] = {command, static_cast<uint8_t>(node)};
  return make_frame(kCobNmt, d, 2);
}
can_frame sync_frame() { return make_frame(kCobSync, nullptr, 0); }
can_frame heartbeat_frame(int node, uint8_t state) { return make_frame(cob_id(kCobHeartbeat, node), &state, 1); }
can_frame emcy_frame(int node, uint16_t error_code, uint8_t error_register) {
  uint8_t d[8] = {};
  put_u16(d, error_code);
  d[2] = error_register;
  return make_frame(cob_id(kCobEmcy, node), d, 8);
}

can_frame axis_feedback_frame(int node, const AxisFeedback& fb) {
  uint8_t d[8];
  put_u32(d, static_cast<uint32_t>(fb.position));
  put_u16(d + 4, static_cast<uint16_t>(fb.velocity));
  put_u16(d + 6, static_cast<uint16_t>(fb.current));
  return make_frame(cob_id(kCobTpdo1, node), d, 8);
}
can_frame statusword_frame(int node, uint16_t sw) {
  uint8_t d[2];
  put_u16(d, sw);
  return make_frame(cob_id(kCobTpdo2, node), d, 2);
}
can_frame controlword_frame(int node, uint16_t cw) {
  uint8_t d[2];
  put_u16(d, cw);
  return make_frame(cob_id(kCobRpdo2, node), d, 2);
}
can_frame target_current_frame(int node, int16_t current) {
  uint8_t d[2];
  put_u16(d, static_cast<uint16_t>(current));
  return make_frame(cob_id(kCobRpdo1, node), d, 2);
}
can_frame target_position_frame(int node, int32_t position) {
  uint8_t d[4];
  put_u32(d, static_cast<uint32_t>(position));
  return make_frame(cob_id(kCobRpdo1, node), d, 4);
}
can_frame target_velocity_frame(int node, int32_t velocity) { return target_position_frame(node, velocity); }
can_frame io_frame(int node, uint8_t bits) { return make_frame(cob_id(kCobTpdo1, node), &bits, 1); }
can_frame trocar_frame(int node, int16_t fx, int16_t fy) {
  uint8_t d[4];
  put_u16(d, static_cast<uint16_t>(fx));
  put_u16(d + 2, static_cast<uint16_t>(fy));
  return make_frame(cob_id(kCobTpdo1, node), d, 4);
}

bool decode_axis_feedback(const can_frame& f, AxisFeedback* out) {
  if (!is_data_frame(f) || f.can_dlc != 8) return false;
  out->position = static_cast<int32_t>(get_u32(f.data));
  out->velocity = static_cast<int16_t>(get_u16(f.data + 4));
  out->current = static_cast<int16_t>(get_u16(f.data + 6));
  return true;
}
bool decode_u16(const can_frame& f, uint16_t* out) {
  if (!is_data_frame(f) || f.can_dlc != 2) return false;
  *out = get_u16(f.data);
  return true;
}
bool decode_i16(const can_frame& f, int16_t* out) {
  uint16_t v;
  if (!decode_u16(f, &v)) return false;
  *out = static_cast<int16_t>(v);
  return true;
}
bool decode_i32(const can_frame& f, int32_t* out) {
  if (!is_data_frame(f) || f.can_dlc != 4) return false;
  *out = static_cast<int32_t>(get_u32(f.data));
  return true;
}
bool decode_u8(const can_frame& f, uint8_t* out) {
  if (!is_data_frame(f) || f.can_dlc != 1) return false;
  *out = f.data[0];
  return true;
}
bool decode_trocar(const can_frame& f, int16_t* fx, int16_t* fy) {
  if (!is_data_frame(f) || f.can_dlc != 4) return false;
  *fx = static_cast<int16_t>(get_u16(f.data));
  *fy = static_cast<int16_t>(get_u16(f.data + 2));
  return true;
}
bool decode_emcy(const can_frame& f, uint16_t* error_code, uint8_t* error_register) {
  if (!is_data_frame(f) || f.can_dlc != 8) return false;
  *error_code = get_u16(f.data);
  *error_register = f.data[2];
  return true;
}
bool decode_nmt(const can_frame& f, uint8_t* command, int* node) {
  if (!is_data_frame(f) || f.can_dlc != 2 || (f.can_id & CAN_SFF_MASK) != kCobNmt) return false;
  *command = f.data[0];
  *node = f.data[1];
  return true;
}

// SDO command specifiers: ccs 1 = download initiate, ccs 2 = upload initiate; scs 3 = download
// response, scs 2 = upload response; 0x80 = abort. Expedited (e = 1) with the size indicated
// (s = 1) and n = 4 - size unused bytes in bits 2-3.
can_frame sdo_request_frame(int node, const SdoMessage& m) {
  uint8_t d[8] = {};
  if (m.kind == SdoKind::kDownloadRequest) {
    d[0] = static_cast<uint8_t>(0x23 | ((4 - m.size) << 2));
    put_u32(d + 4, m.value);
  } else if (m.kind == SdoKind::kUploadRequest) {
    d[0] = 0x40;
  } else {
    d[0] = 0x80;
    put_u32(d + 4, m.value);
  }
  put_u16(d + 1, m.index);
  d[3] = m.subindex;
  return make_frame(cob_id(kCobSdoRx, node), d, 8);
}

can_frame sdo_response_frame(int node, const SdoMessage& m) {
  uint8_t d[8] = {};
  if (m.kind == SdoKind::kDownloadResponse) {
    d[0] = 0x60;
  } else if (m.kind == SdoKind::kUploadResponse) {
    d[0] = static_cast<uint8_t>(0x43 | ((4 - m.size) << 2));
    put_u32(d + 4, m.value);
  } else {
    d[0] = 0x80;
    put_u32(d + 4, m.value);
  }
  put_u16(d + 1, m.index);
  d[3] = m.subindex;
  return make_frame(cob_id(kCobSdoTx, node), d, 8);
}

SdoMessage decode_sdo(const can_frame& f, bool from_client) {
  SdoMessage m;
  if (!is_data_frame(f) || f.can_dlc != 8) return m;
  const uint8_t cs = f.data[0];
  m.index = get_u16(f.data + 1);
  m.subindex = f.data[3];
  m.value = get_u32(f.data + 4);
  if (cs == 0x80) {
    m.kind = SdoKind::kAbort;
    return m;
  }
  const int command = cs >> 5;
  const bool expedited_sized = (cs & 0x03) == 0x03;
  const uint8_t size = static_cast<uint8_t>(4 - ((cs >> 2) & 0x03));
  if (from_client) {
    if (command == 1 && expedited_sized) {
      m.kind = SdoKind::kDownloadRequest;
      m.size = size;
    } else if (command == 2 && cs == 0x40) {
      m.kind = SdoKind::kUploadRequest;
    }
  } else {
    if (command == 3 && cs == 0x60) {
      m.kind = SdoKind::kDownloadResponse;
    } else if (command == 2 && expedited_sized) {
      m.kind = SdoKind::kUploadResponse;
      m.size = size;
    }
  }
  if (m.size && m.size < 4) m.value &= (1u << (8 * m.size)) - 1u;
  return m;
}

BusCondition bus_condition_of(const can_frame& f) {
  if (!(f.can_id & CAN_ERR_FLAG)) return BusCondition::kOk;
  if (f.can_id & CAN_ERR_BUSOFF) return BusCondition::kBusOff;
  if ((f.can_id & CAN_ERR_CRTL) && f.can_dlc >= 2 &&
      (f.data[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))) {
    return BusCondition::kErrorPassive;
  }
  return BusCondition::kOtherError;
}

can_frame bus_off_error_frame() {
  can_frame f;
  std::memset(&f, 0, sizeof f);
  f.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  f.can_dlc = CAN_ERR_DLC;
  return f;
}

can_frame error_passive_error_frame() {
  can_frame f;
  std::memset(&f, 0, sizeof f);
  f.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  f.can_dlc = CAN_ERR_DLC;
  f.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  return f;
}

int worst_case_frame_bits(int length) { return 47 + 8 * length + (34 + 8 * length - 1) / 4; }

}  // namespace suture::can
