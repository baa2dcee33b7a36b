#include "sim_hal/cut_channel.h"

#include <algorithm>
#include <limits>

namespace suture::sim {

namespace {
constexpr double kDegenerateSegment_m2 = 1e-18;
}

void CutChannel::clear() {
  count_ = 0;
  full_ = false;
  closed_ = false;
  front_.setZero();
  first_solid_recorded_ = last_solid_recorded_ = -1;
}

void CutChannel::record(const Vec3& p) {
  if (count_ >= kMaxChannelPoints) {
    full_ = true;
    return;
  }
  points_[count_++] = p;
  const int k = count_ - 2;  // the segment the new point closes
  if (k < 0) return;
  segment_[k] = points_[k + 1] - points_[k];
  segment_length_sq_[k] = segment_[k].squaredNorm();
  if (segment_length_sq_[k] >= kDegenerateSegment_m2) {
    if (first_solid_recorded_ < 0) first_solid_recorded_ = k;
    last_solid_recorded_ = k;
  }
}

void CutChannel::rescan_recorded() {
  first_solid_recorded_ = last_solid_recorded_ = -1;
  for (int k = 0; k + 1 < count_; ++k) {
    if (segment_length_sq_[k] < kDegenerateSegment_m2) continue;
    if (first_solid_recorded_ < 0) first_solid_recorded_ = k;
    last_solid_recorded_ = k;
  }
}

void CutChannel::solid_range(int* first, int* last) const {
  *first = first_solid_recorded_;
  *last = last_solid_recorded_;
  const int k = count_ - 1;  // the live front's segment, when the front is a vertex of its own
  if (vertex_count() > count_ && (front_ - points_[k]).squaredNorm() >= kDegenerateSegment_m2) {
    if (*first < 0) *first = k;
    *last = k;
  }
}

void CutChannel::start(const Vec3& entry_point) {
  clear();
  record(entry_point);
  front_ = entry_point;
}

double CutChannel::advance(const Vec3& tip, const Vec3& cut_direction) {
  if (count_ == 0) return 0.0;
  const double progress = (tip - front_).dot(cut_direction);
  if (progress <= 0.0) return 0.0;
  front_ += progress * cut_direction;
  if ((front_ - points_[count_ - 1]).norm() >= spacing_m_) record(front_);
  return progress;
}

void CutChannel::turn_towards(const Vec3& displacement) {
  if (count_ == 0) return;
  front_ += displacement;
  if ((front_ - points_[count_ - 1]).norm() >= spacing_m_) record(front_);
}

void CutChannel::close_at(const Vec3& exit_point, int recorded_before_exit) {
  // What the tip cut while tenting the far surface out lay beyond the surface: it springs back.
  if (recorded_before_exit >= 1 && recorded_before_exit < count_) {
    count_ = recorded_before_exit;
    full_ = false;
    rescan_recorded();
  }
  front_ = exit_point;
  record(exit_point);
  closed_ = true;
}

int CutChannel::vertex_count() const {
  if (count_ == 0) return 0;
  // The live front is a vertex of its own unless it was just recorded.
  return (front_ - points_[count_ - 1]).squaredNorm() > 0.0 ? count_ + 1 : count_;
}

Vec3 CutChannel::deviation(const Vec3& p, const Vec3& fallback_direction, Vec3* direction,
                           int* segment_hint) const {
  const int n = vertex_count();
  *direction = fallback_direction;
  if (n == 0) return Vec3::Zero();
  if (n == 1) {
    // Only the entry point so far: the channel runs along the cutting direction from it.
    const Vec3 offset = p - vertex(0);
    return offset - offset.dot(fallback_direction) * fallback_direction;
  }
  int first = -1, last = -1;
  solid_range(&first, &last);
  if (first < 0) {
    const Vec3 offset = p - vertex(0);
    return offset - offset.dot(fallback_direction) * fallback_direction;
  }
  // With a hint (the segment nearest to the neighbouring sample of the needle), only the
  // segments around it: consecutive samples of the needle lie a few segments apart.
  int begin = first, end = last;
  if (segment_hint != nullptr && *segment_hint >= 0) {
    begin = std::max(first, *segment_hint - kHintWindow);
    end = std::min(last, *segment_hint + kHintWindow);
  }
  const double unbounded = std::numeric_limits<double>::infinity();
  double best_distance_sq = unbounded;
  Vec3 best_deviation = Vec3::Zero();
  int best_segment = begin;
  bool found = false;
  // The live front's segment (k = count_ - 1, when the front is a vertex of its own) is not
  // recorded; every other one is read from the record.
  const int front_segment = count_ - 1;
  const Vec3 front_vector = front_ - points_[front_segment];
  const double front_length_sq = front_vector.squaredNorm();
  for (int k = begin; k <= end; ++k) {
    const bool live = k == front_segment;
    const Vec3& segment = live ? front_vector : segment_[k];
    const double length_sq = live ? front_length_sq : segment_length_sq_[k];
    if (length_sq < kDegenerateSegment_m2) continue;
    const Vec3& start = points_[k];
    double t = (p - start).dot(segment) / length_sq;
    // Only an open channel's last segment runs on past its end: the tip may be up to a spacing
    // ahead of the last vertex. Nothing was cut before the entry or beyond the exit.
    t = std::clamp(t, 0.0, k == last && !closed_ ? unbounded : 1.0);
    const Vec3 deviation = p - (start + t * segment);
    const double distance_sq = deviation.squaredNorm();
    if (distance_sq < best_distance_sq) {
      best_distance_sq = distance_sq;
      best_deviation = deviation;
      best_segment = k;
      found = true;
    }
  }
  if (found) {
    const bool live = best_segment == front_segment;
    const Vec3& segment = live ? front_vector : segment_[best_segment];
    *direction = segment / std::sqrt(live ? front_length_sq : segment_length_sq_[best_segment]);
  }
  if (segment_hint != nullptr) *segment_hint = best_segment;
  return best_deviation;
}

}  // namespace suture::sim
