#include "sim_hal/needle.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace suture::sim {

const char* needle_phase_name(NeedlePhase phase) {
  switch (phase) {
    case NeedlePhase::kOutside: return "outside";
    case NeedlePhase::kIndenting: return "indenting";
    case NeedlePhase::kInserted: return "inserted";
    case NeedlePhase::kExited: return "exited";
  }
  return "unknown";
}

void NeedleModel::configure(const NeedleParams& params, const TissueBlock* block) {
  params_ = params;
  block_ = block;
  state_ = NeedleState{};
  // Samples sit at the middle of kNeedleSamples equal pieces of the arc, each standing for the
  // piece's length, so the inserted length is (samples inside) * sample_length_m_.
  for (int j = 0; j < kNeedleSamples; ++j) {
    const double angle = (j + 0.5) * params_.arc_rad / kNeedleSamples;
    sample_local_[j] = point_local(angle);
    sample_direction_local_[j] = travel_direction_local(angle);
  }
  sample_length_m_ = params_.radius_m * params_.arc_rad / kNeedleSamples;
  have_previous_tip_ = false;
  clear_channel();
  place(Pose::identity());
}

Vec3 NeedleModel::point_local(double angle_from_tip_rad) const {
  return params_.radius_m *
         Vec3(std::cos(angle_from_tip_rad), 0.0, std::sin(angle_from_tip_rad));
}

Vec3 NeedleModel::travel_direction_local(double angle_from_tip_rad) const {
  return Vec3(std::sin(angle_from_tip_rad), 0.0, -std::cos(angle_from_tip_rad));
}

double NeedleModel::distance_to_arc(const Pose& needle_world, const Vec3& world_point) const {
  const Vec3 q = needle_world.R.transpose() * (world_point - needle_world.p);
  double angle = std::atan2(q.z(), q.x());
  if (angle < 0.0) angle += 2.0 * M_PI;
  if (angle <= params_.arc_rad) return (q - point_local(angle)).norm();
  // Beyond the arc: the nearer end (tip or tail).
  return std::min((q - point_local(0.0)).norm(), (q - point_local(params_.arc_rad)).norm());
}

void NeedleModel::place(const Pose& needle_world) {
  state_.pose_world = needle_world;
  state_.tip_world = needle_world * point_local(0.0);
  const Vec3 tangent = needle_world.R * travel_direction_local(0.0);
  const Vec3 normal = needle_world.R.col(1);
  state_.tip_frame_world.col(0) = tangent;
  state_.tip_frame_world.col(1) = normal;
  state_.tip_frame_world.col(2) = tangent.cross(normal);
  // A teleported tip must not be taken for one that crossed the surface on its way.
  have_previous_tip_ = false;
}

void NeedleModel::set_holder(int holder, const Pose& needle_in_tip) {
  state_.holder = holder;
  state_.needle_in_tip = holder >= 0 ? needle_in_tip : Pose::identity();
}

void NeedleModel::clear_channel() {
  state_.channel_point_count = 0;
  state_.channel_full = false;
}

void NeedleModel::append_channel_point(const Vec3& p) {
  if (state_.channel_point_count >= kMaxChannelPoints) {
    state_.channel_full = true;
    return;
  }
  channel_[state_.channel_point_count++] = p;
}

void NeedleModel::extend_channel(const Vec3& tip, const Vec3& tip_direction) {
  // Only forward progress cuts: a tip pushed sideways compresses the tissue, it does not lay
  // a new channel (that deviation is what the lateral force measures).
  const Vec3& head = channel_[state_.channel_point_count - 1];
  if ((tip - head).dot(tip_direction) >= params_.channel_spacing_m) append_channel_point(tip);
}

bool NeedleModel::tip_ahead_of_channel(const Vec3& tip) const {
  const int n = state_.channel_point_count;
  if (n == 0) return true;
  if (n == 1) return (tip - channel_[0]).squaredNorm() > 0.0;
  return (tip - channel_[n - 1]).dot(channel_[n - 1] - channel_[n - 2]) > 0.0;
}

Vec3 NeedleModel::deviation_from_channel(const Vec3& p, Vec3* channel_direction) const {
  const int n = state_.channel_point_count;
  if (n == 0) {
    *channel_direction = state_.tip_frame_world.col(0);
    return Vec3::Zero();
  }
  if (n == 1) {
    // Only the entry point so far: the channel is taken along the tip's direction of travel.
    const Vec3 direction = state_.tip_frame_world.col(0);
    const Vec3 offset = p - channel_[0];
    *channel_direction = direction;
    return offset - offset.dot(direction) * direction;
  }
  double best_distance_sq = std::numeric_limits<double>::infinity();
  Vec3 best_deviation = Vec3::Zero();
  Vec3 best_direction = state_.tip_frame_world.col(0);
  const double unbounded = std::numeric_limits<double>::infinity();
  for (int k = 0; k + 1 < n; ++k) {
    const Vec3 segment = channel_[k + 1] - channel_[k];
    const double length_sq = segment.squaredNorm();
    if (length_sq < 1e-18) continue;
    double t = (p - channel_[k]).dot(segment) / length_sq;
    // The first and last segments extend beyond their ends: the tip runs up to one spacing
    // ahead of the last recorded point, and that is fresh cut, not a deviation.
    const double t_min = k == 0 ? -unbounded : 0.0;
    const double t_max = k + 2 == n ? unbounded : 1.0;
    t = std::clamp(t, t_min, t_max);
    const Vec3 deviation = p - (channel_[k] + t * segment);
    const double distance_sq = deviation.squaredNorm();
    if (distance_sq < best_distance_sq) {
      best_distance_sq = distance_sq;
      best_deviation = deviation;
      best_direction = segment / std::sqrt(length_sq);
    }
  }
  *channel_direction = best_direction;
  return best_deviation;
}

void NeedleModel::update_tip_phase(const Vec3& tip, const Vec3& tip_direction,
                                   const Vec3& tip_velocity) {
  const bool inside = block_->contains(tip);
  const bool previous_inside = have_previous_tip_ && block_->contains(previous_tip_);
  state_.tip_in_tissue = inside;
  state_.indentation_m = 0.0;

  switch (state_.phase) {
    case NeedlePhase::kOutside: {
      if (!inside) break;
      // A new stitch starts where the tip met the surface.
      Vec3 normal;
      block_->depth_below_nearest_face(tip, &normal);
      Vec3 contact_point = block_->project_to_face(tip, normal);
      if (have_previous_tip_ && !previous_inside) {
        contact_point = block_->boundary_crossing(previous_tip_, tip, /*leaving=*/false);
        block_->depth_below_nearest_face(contact_point, &normal);
      }
      state_.entered = false;
      state_.exited = false;
      state_.passed_through = false;
      state_.peak_surface_force_n = 0.0;
      state_.peak_lateral_deviation_m = 0.0;
      clear_channel();
      append_channel_point(contact_point);
      indent_normal_world_ = normal;
      indent_origin_world_ = contact_point;
      state_.phase = NeedlePhase::kIndenting;
      [[fallthrough]];
    }
    case NeedlePhase::kIndenting: {
      if (!inside) {
        // Lifted off before the surface gave way: the tissue recovers, nothing was cut.
        clear_channel();
        state_.phase = NeedlePhase::kOutside;
        break;
      }
      const double indentation = std::max(0.0, (indent_origin_world_ - tip).dot(indent_normal_world_));
      const double resistance = params_.puncture_stiffness_n_per_m * indentation;
      state_.peak_surface_force_n = std::max(state_.peak_surface_force_n, resistance);
      if (tip_ahead_of_channel(tip)) extend_channel(tip, tip_direction);
      if (resistance >= params_.puncture_force_n) {
        // The surface gives way: the resistance drops to the cutting force from now on.
        state_.entered = true;
        state_.entry_point_world = indent_origin_world_;
        state_.phase = NeedlePhase::kInserted;
      } else {
        state_.indentation_m = indentation;
        state_.surface_force_world = resistance * indent_normal_world_;
      }
      break;
    }
    case NeedlePhase::kInserted: {
      if (inside) {
        if (!tip_ahead_of_channel(tip)) break;   // moving back inside its own channel
        const double forward_speed = tip_velocity.dot(tip_direction);
        if (forward_speed > 0.0) {
          state_.cutting_force_world =
              -params_.cutting_force_n *
              std::tanh(forward_speed / params_.velocity_smoothing_m_per_s) * tip_direction;
        }
        extend_channel(tip, tip_direction);
        break;
      }
      const Vec3 crossing = previous_inside
                                ? block_->boundary_crossing(previous_tip_, tip, /*leaving=*/true)
                                : tip;
      if ((crossing - state_.entry_point_world).norm() < params_.withdraw_radius_m) {
        // Pulled back out where it went in: the stitch is undone.
        state_.entered = false;
        clear_channel();
        state_.phase = NeedlePhase::kOutside;
      } else {
        state_.exited = true;
        state_.exit_point_world = crossing;
        append_channel_point(crossing);
        state_.phase = NeedlePhase::kExited;
      }
      break;
    }
    case NeedlePhase::kExited: {
      if (!inside) break;
      const Vec3 crossing = have_previous_tip_ && !previous_inside
                                ? block_->boundary_crossing(previous_tip_, tip, /*leaving=*/false)
                                : tip;
      // Backing into its own exit hole continues the stitch; a second bite elsewhere while the
      // body is still in the first channel is not modelled (the tip passes freely).
      if ((crossing - state_.exit_point_world).norm() < params_.withdraw_radius_m) {
        state_.exited = false;
        state_.phase = NeedlePhase::kInserted;
      }
      break;
    }
  }
}

void NeedleModel::accumulate_tissue_forces(const Vec3& reference_point, const Vec3& linear_velocity,
                                           const Vec3& angular_velocity) {
  const Pose& pose = state_.pose_world;
  const double ds = sample_length_m_;
  int channel_count = 0;
  int inside_count = 0;
  double max_deviation = 0.0;
  // Walking from the tip to the tail, the first unbroken run of samples inside the tissue is
  // the part that went in through the channel. Any later run (say the tail of a half circle
  // pushed flat onto the surface) presses on the tissue from outside the channel.
  bool run_started = false;
  bool run_ended = false;
  for (int j = 0; j < kNeedleSamples; ++j) {
    const Vec3 s = pose * sample_local_[j];
    if (!block_->contains(s)) {
      run_ended = run_started;
      continue;
    }
    run_started = true;
    ++inside_count;
    if (run_ended) {
      Vec3 outward;
      const double depth = block_->depth_below_nearest_face(s, &outward);
      const Vec3 push = params_.lateral_stiffness_n_per_m2 * depth * ds * outward;
      state_.lateral_force_world += push;
      state_.torque_about_center_world += (s - pose.p).cross(push);
      continue;
    }
    ++channel_count;
    const Vec3 needle_direction = pose.R * sample_direction_local_[j];
    const Vec3 velocity = linear_velocity + angular_velocity.cross(s - reference_point);

    // Friction along the needle, per unit inserted length.
    const double sliding_speed = velocity.dot(needle_direction);
    const double friction_per_length =
        params_.friction_viscous_n_s_per_m2 * sliding_speed +
        params_.friction_coulomb_n_per_m *
            std::tanh(sliding_speed / params_.velocity_smoothing_m_per_s);
    const Vec3 friction = -friction_per_length * ds * needle_direction;

    // Lateral compression: the tissue pushes the needle back towards the channel it cut.
    Vec3 channel_direction;
    const Vec3 deviation = deviation_from_channel(s, &channel_direction);
    const Vec3 lateral_velocity = velocity - velocity.dot(channel_direction) * channel_direction;
    const Vec3 lateral = -(params_.lateral_stiffness_n_per_m2 * deviation +
                           params_.lateral_damping_n_s_per_m2 * lateral_velocity) * ds;
    max_deviation = std::max(max_deviation, deviation.norm());

    state_.friction_force_world += friction;
    state_.lateral_force_world += lateral;
    state_.torque_about_center_world += (s - pose.p).cross(friction + lateral);
  }
  state_.inserted_length_m = channel_count * ds;
  state_.max_lateral_deviation_m = max_deviation;
  state_.peak_lateral_deviation_m = std::max(state_.peak_lateral_deviation_m, max_deviation);

  if (state_.phase == NeedlePhase::kExited && inside_count == 0) {
    // The whole needle has been pulled through: the stitch is done.
    state_.passed_through = true;
    ++state_.stitches_completed;
    state_.phase = NeedlePhase::kOutside;
  }
}

void NeedleModel::step(const Pose& needle_world, const Vec3& reference_point,
                       const Vec3& linear_velocity, const Vec3& angular_velocity) {
  const bool had_previous_tip = have_previous_tip_;
  place(needle_world);
  have_previous_tip_ = had_previous_tip;

  state_.force_world.setZero();
  state_.torque_about_center_world.setZero();
  state_.surface_force_world.setZero();
  state_.cutting_force_world.setZero();
  state_.friction_force_world.setZero();
  state_.lateral_force_world.setZero();
  state_.inserted_length_m = 0.0;
  state_.max_lateral_deviation_m = 0.0;

  if (block_ != nullptr) {
    const Vec3 tip = state_.tip_world;
    const Vec3 tip_velocity = linear_velocity + angular_velocity.cross(tip - reference_point);
    update_tip_phase(tip, state_.tip_frame_world.col(0), tip_velocity);
    if (state_.phase == NeedlePhase::kInserted || state_.phase == NeedlePhase::kExited) {
      accumulate_tissue_forces(reference_point, linear_velocity, angular_velocity);
    }
    const Vec3 tip_force = state_.surface_force_world + state_.cutting_force_world;
    state_.torque_about_center_world += (tip - needle_world.p).cross(tip_force);
    state_.force_world = tip_force + state_.friction_force_world + state_.lateral_force_world;
  }
  previous_tip_ = state_.tip_world;
  have_previous_tip_ = true;
}

}  // namespace suture::sim
