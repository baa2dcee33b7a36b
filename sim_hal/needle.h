// The circular suture needle of the simulated world and its interaction with the tissue.
//
// Needle frame: origin at the centre of the circle, the arc in the frame's x-z plane. A point of
// the needle at angle phi (measured from the tip, phi in [0, arc]) is
//     r (cos phi, 0, sin phi),
// so the tip is at r (1, 0, 0) and the body lies at increasing phi. Travelling tip-first, a point
// moves along (sin phi, 0, -cos phi): a positive rotation about the needle's own +y axis drives
// the needle forward along its circle (the tip first goes along -z). With the needle y axis
// along the stitch frame's y_s, this is the paper's eq. (2) direction (alpha decreasing).
//
// Needle-tip frame (for the out-of-tangent metric): x = tangent, direction of travel; y = the
// needle frame's y axis (normal of the circle plane); z = x cross y = radially outward.
//
// Model, per simulation step (docs/sim_world.md states it with the numbers):
//  - before puncture the tip indents the surface: resistance k_p * indentation along the face
//    normal; when it reaches the puncture force the surface gives way and the force drops;
//  - after puncture, while the tip advances into fresh tissue, a cutting force opposes it;
//  - the tip's path inside the tissue is recorded as the cut channel (fixed-capacity array);
//  - every sampled point of the needle inside the tissue feels a friction along the needle
//    (viscous + regularised Coulomb, per unit inserted length) and a lateral spring-damper
//    pulling it back to the channel (per unit length): a needle that follows its own circle
//    stays in its channel and feels almost no lateral force;
//  - when the tip leaves the tissue again its exit point is recorded;
//  - a part of the needle inside the tissue that is not connected to the tip through the
//    channel (a second run of inside samples) is pushed straight out of the nearest face.
//
// Part of sim_hal; used by World (sim_hal/world.h). Nothing here allocates.
#pragma once

#include "core/model/model.h"
#include "sim_hal/tissue.h"

#include <cstdint>

namespace suture::sim {

constexpr int kNeedleSamples = 64;           // sampled points along the arc
constexpr int kMaxChannelPoints = 512;       // capacity of the recorded cut channel

struct NeedleParams {
  double radius_m = 0.00875;                 // GL-222: 17.5 mm external diameter
  double arc_rad = 3.14159265358979323846;   // half circle
  // Puncture: the surface resists the tip with k_p * indentation until this force, then yields.
  double puncture_stiffness_n_per_m = 2000.0;
  double puncture_force_n = 0.8;
  // Resistance at the tip while it cuts fresh tissue (after puncture), at speeds above the
  // smoothing speed below.
  double cutting_force_n = 0.3;
  // Friction along the inserted part: per metre of inserted needle, viscous (per m/s) and
  // Coulomb (regularised with tanh(v / smoothing speed)).
  double friction_viscous_n_s_per_m2 = 2000.0;
  double friction_coulomb_n_per_m = 5.0;
  double velocity_smoothing_m_per_s = 0.001;
  // Lateral compression of the tissue around the needle: per metre of inserted needle, per
  // metre of deviation from the channel (N/m^2) and per m/s of lateral velocity.
  double lateral_stiffness_n_per_m2 = 5.0e4;
  double lateral_damping_n_s_per_m2 = 100.0;
  // A new channel point is recorded each time the tip has advanced this far into fresh tissue.
  double channel_spacing_m = 0.0003;
  // A tip that leaves the tissue within this distance of its entry point has been withdrawn
  // (the stitch is undone); farther away, it has exited through the far side.
  double withdraw_radius_m = 0.002;
};

enum class NeedlePhase : uint8_t {
  kOutside,     // tip not in the tissue (no stitch in progress, or the needle has passed through)
  kIndenting,   // tip pressing on the surface, not yet punctured
  kInserted,    // punctured, tip inside the tissue
  kExited,      // tip came out through the far side; the needle body is still in the channel
};

const char* needle_phase_name(NeedlePhase phase);

struct NeedleState {
  int holder = -1;                 // 0 = PSM1, 1 = PSM2, -1 = nobody
  Pose needle_in_tip;              // needle frame in the holder's tool-tip frame (holder >= 0)
  Pose pose_world;                 // needle frame in the world
  Vec3 tip_world = Vec3::Zero();
  Mat3 tip_frame_world = Mat3::Identity();   // x = tangent (travel), y = circle normal

  NeedlePhase phase = NeedlePhase::kOutside;
  bool tip_in_tissue = false;
  bool entered = false;            // the tip has punctured the surface (this stitch)
  bool exited = false;             // the tip has come out again (this stitch)
  bool passed_through = false;     // entered, exited and no part of the needle left inside
  int stitches_completed = 0;
  Vec3 entry_point_world = Vec3::Zero();   // valid when entered
  Vec3 exit_point_world = Vec3::Zero();    // valid when exited
  double inserted_length_m = 0.0;  // arc length of the needle inside the tissue via the channel
  double indentation_m = 0.0;      // before puncture: how far the tip presses the surface in
  double peak_surface_force_n = 0.0;   // largest puncture resistance of this stitch
  int channel_point_count = 0;
  bool channel_full = false;       // the channel reached kMaxChannelPoints; later points dropped

  // Forces and torque ON the needle from the tissue, world frame (what the holder feels).
  Vec3 force_world = Vec3::Zero();
  Vec3 torque_about_center_world = Vec3::Zero();   // about the needle frame origin
  Vec3 surface_force_world = Vec3::Zero();    // puncture resistance
  Vec3 cutting_force_world = Vec3::Zero();
  Vec3 friction_force_world = Vec3::Zero();
  // The tissue-compressing part: the channel's lateral spring-damper, plus the push-out of any
  // part of the needle inside the tissue that did not get there through the channel.
  Vec3 lateral_force_world = Vec3::Zero();
  double max_lateral_deviation_m = 0.0;       // over the inserted samples, this step
  double peak_lateral_deviation_m = 0.0;      // since the stitch started
};

class NeedleModel {
 public:
  void configure(const NeedleParams& params, const TissueBlock* block);
  const NeedleParams& params() const { return params_; }

  // Geometry, in the needle frame.
  Vec3 point_local(double angle_from_tip_rad) const;
  Vec3 travel_direction_local(double angle_from_tip_rad) const;
  // Distance from a world point to the needle's arc, for the needle at needle_world.
  double distance_to_arc(const Pose& needle_world, const Vec3& world_point) const;

  // Places the needle without touching its tissue state (start-up, grasp changes).
  void place(const Pose& needle_world);
  void set_holder(int holder, const Pose& needle_in_tip);

  // Moves the needle to needle_world and computes the tissue forces on it. The needle moves as
  // a rigid body with (linear_velocity at reference_point, angular_velocity), world frame; a
  // free needle passes zeros.
  void step(const Pose& needle_world, const Vec3& reference_point, const Vec3& linear_velocity,
            const Vec3& angular_velocity);

  const NeedleState& state() const { return state_; }
  const Vec3& channel_point(int i) const { return channel_[i]; }

 private:
  void update_tip_phase(const Vec3& tip, const Vec3& tip_direction, const Vec3& tip_velocity);
  void clear_channel();
  void append_channel_point(const Vec3& p);
  bool tip_ahead_of_channel(const Vec3& tip) const;
  // Records the tip as the channel's new head once it has advanced a spacing along its own
  // direction of travel beyond the current head.
  void extend_channel(const Vec3& tip, const Vec3& tip_direction);
  // Closest-point deviation of p from the channel polyline, perpendicular to it; the two end
  // segments are extended so the tip (just ahead of the last point) is not counted as off.
  Vec3 deviation_from_channel(const Vec3& p, Vec3* channel_direction) const;
  void accumulate_tissue_forces(const Vec3& reference_point, const Vec3& linear_velocity,
                                const Vec3& angular_velocity);

  NeedleParams params_;
  const TissueBlock* block_ = nullptr;
  NeedleState state_;
  Vec3 sample_local_[kNeedleSamples];
  Vec3 sample_direction_local_[kNeedleSamples];
  double sample_length_m_ = 0.0;   // arc length each sample stands for
  Vec3 channel_[kMaxChannelPoints];
  Vec3 previous_tip_ = Vec3::Zero();
  bool have_previous_tip_ = false;
  Vec3 indent_normal_world_ = Vec3::UnitZ();   // face the tip is pressing on
  Vec3 indent_origin_world_ = Vec3::Zero();    // where it first touched it
};

}  // namespace suture::sim
