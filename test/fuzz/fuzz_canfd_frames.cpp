// libFuzzer target: the CAN FD frame decoders of hal/socketcan/canfd_frames.h, fed frames as the
// port receives them (any identifier flags, any length byte, any payload) and with any axis or
// target count the caller might pass.
//
// Input: a sequence of 71-byte records:
//   count i8 (the axes or targets the caller expects: negative, 0 and past the frame's capacity
//   included), can_id u32 little-endian (flags included), len u8 (not clamped: a broken driver
//   may hand anything), flags u8, 64 data bytes.
// Each decoder writes into an array exactly as large as the FD layout allows (8 axes of packed
// feedback, 32 current targets, 16 i32 targets), so a decoder that accepted a count its frame
// cannot hold would write past it (AddressSanitizer). What a decoder accepts is checked against
// the frame it came from: the length is the one the count takes, and the frame builder writes
// the decoded values back to the same bytes (a packed position of -8388608, the one 24-bit value
// the builder never writes because it saturates at +-8388607, comes back as -8388607).
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "hal/socketcan/canfd_frames.h"

using namespace suture::can;

namespace {

constexpr size_t kRecordBytes = 1 + 4 + 1 + 1 + CANFD_MAX_DLEN;
constexpr int kMaxCurrentTargets = CANFD_MAX_DLEN / 2;
constexpr int kMaxI32Targets = CANFD_MAX_DLEN / 4;

canfd_frame frame_from(const uint8_t* p) {
  canfd_frame f;
  std::memset(&f, 0, sizeof f);
  f.can_id = static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
             static_cast<uint32_t>(p[3]) << 24;
  f.len = p[4];
  f.flags = p[5];
  std::memcpy(f.data, p + 6, CANFD_MAX_DLEN);
  return f;
}

bool is_data_frame(const canfd_frame& f) { return !(f.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG)); }

void require(bool holds) {
  if (!holds) __builtin_trap();
}

// An accepted frame has the length `payload` bytes take, and is a data frame.
void check_accepted(const canfd_frame& f, int payload) {
  require(is_data_frame(f));
  require(payload >= 1 && payload <= CANFD_MAX_DLEN);
  require(static_cast<int>(f.len) == fd_length_for(payload));
}

// The builder's frame carries the same payload bytes and length as the decoded one.
void check_same_payload(const canfd_frame& built, const canfd_frame& f, int payload) {
  require(built.len == f.len);
  require(std::memcmp(built.data, f.data, static_cast<size_t>(payload)) == 0);
}

void packed_feedback(const canfd_frame& f, int count) {
  PackedAxisFeedback axes[kFdMaxAxes];
  if (!decode_packed_feedback(f, count, axes)) return;
  check_accepted(f, kFdAxisBytes * count);
  require(count <= kFdMaxAxes);
  bool saturated = false;
  for (int k = 0; k < count; ++k) {
    require(axes[k].position >= -kFdPositionMax - 1 && axes[k].position <= kFdPositionMax);
    saturated = saturated || axes[k].position == -kFdPositionMax - 1;
  }
  const int first_node = static_cast<int>(f.can_id & CAN_SFF_MASK) - 0x180;
  const canfd_frame built = packed_feedback_frame(first_node, axes, count, (f.flags & CANFD_BRS) != 0);
  require((built.can_id & CAN_SFF_MASK) == (f.can_id & CAN_SFF_MASK));
  if (!saturated) {
    check_same_payload(built, f, kFdAxisBytes * count);
    return;
  }
  PackedAxisFeedback again[kFdMaxAxes];
  require(decode_packed_feedback(built, count, again));
  for (int k = 0; k < count; ++k) {
    const int32_t expected = axes[k].position < -kFdPositionMax ? -kFdPositionMax : axes[k].position;
    require(again[k].position == expected && again[k].velocity == axes[k].velocity &&
            again[k].current == axes[k].current && again[k].status == axes[k].status);
  }
}

void current_targets(const canfd_frame& f, int count) {
  int16_t current[kMaxCurrentTargets];
  if (!decode_packed_current_targets(f, count, current)) return;
  check_accepted(f, 2 * count);
  const canfd_frame built = packed_current_targets_frame(0, current, count, false);
  check_same_payload(built, f, 2 * count);
}

void i32_targets(const canfd_frame& f, int count) {
  int32_t values[kMaxI32Targets];
  if (!decode_packed_i32_targets(f, count, values)) return;
  check_accepted(f, 4 * count);
  const canfd_frame built = packed_i32_targets_frame(0, values, count, false);
  check_same_payload(built, f, 4 * count);
}

// The IO and trocar PDOs of the FD layout: a short FD frame taken as a classic one.
void short_frame(const canfd_frame& f) {
  can_frame classic;
  if (!short_fd_as_classic(f, &classic)) {
    require(f.len > CAN_MAX_DLEN);
    return;
  }
  require(f.len <= CAN_MAX_DLEN && classic.can_dlc == f.len && classic.can_id == f.can_id);
  require(std::memcmp(classic.data, f.data, f.len) == 0);
  // Through the port's wire frame and back, as the backend's receive path moves it.
  can_frame back;
  require(classic_of(wire_of(classic), &back) && std::memcmp(&back, &classic, sizeof back) == 0);
  require(!classic_of(wire_of(f), &back));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  for (size_t at = 0; at + kRecordBytes <= size; at += kRecordBytes) {
    const int count = static_cast<int8_t>(data[at]);
    const canfd_frame f = frame_from(data + at + 1);
    packed_feedback(f, count);
    current_targets(f, count);
    i32_targets(f, count);
    short_frame(f);
    // The length the port would send for this many bytes.
    const int length = fd_length_for(f.len);
    require(f.len > CANFD_MAX_DLEN ? length == -1 : length >= f.len);
  }
  return 0;
}
