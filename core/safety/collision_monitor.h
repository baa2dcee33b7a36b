// The collision monitor of the safety stage: the two PSMs' instruments against each other and
// against the forbidden regions of the controller's configuration, on the commanded configuration
// of every tick, before the frame goes out (core/safety/command_safety.h, CollisionMonitor hook).
//
// Shapes. Each PSM's parts are the capsules of its URDF (<collision>, core/model/model.h
// CollisionCapsule: shaft, wrist, jaws). Forbidden regions are oriented boxes (the phantom) and
// half-spaces (the table), from /safety/collision/... (core/config), never from the simulator.
// A box may have an opening (the selected stitch's zone): a square prism along the box's z axis
// through it, centred where the caller puts it every tick (collision_set_opening); the region is
// then the (up to 4, convex) boxes around the prism, and a pair's distance the least over them.
// A pair is a part of PSM1 and a part of PSM2, or a part and a region that applies to it
// (a region's `parts`: the capsule names it applies to, or every part).
//
// Distances. A pair's distance is signed: the distance of the shapes when apart, minus the depth
// of the overlap when they overlap (two capsules: the segments' distance less both radii; a
// capsule and a box: the segment's signed distance to the box less the radius, the depth below
// the nearest face inside it). libccd 2.1 has intersection tests, not a distance query, so "under
// t" is an intersection: of the other shape with the capsule swept by t more (for t < 0 down to a
// bare segment, then with the box shrunk by the rest on every side), by libccd's MPR
// (ccdMPRIntersect, which allocates nothing; its tolerance set to 1e-10 m from libccd's 1e-4).
// Not GJK: ccdGJKIntersect (even with 10000 iterations) said "apart" for swept capsules that
// overlapped slightly, which put bisected distances up to 1 mm too far (test_collision_distance's
// random pairs, 28 failures; the reason inside libccd not traced). Not a penetration query
// either: EPA allocates, and MPR's depth is along a direction guessed from the shapes' centres.
// A cheap bounding-sphere test first skips pairs that are far; then closed-form bounds decide
// every pair whose distance is more than 1 um from the threshold (two segments' distance exactly,
// a segment and a box between its bounding box's gap and its points' depths:
// core/safety/collision_bounds.h), and libccd answers only the rest, as it answered them before.
// A half-space has no support function and needs none: its distance is closed-form. The distance a fault publishes is found by bisection of t (to
// kCollisionDistanceResolution), down to the deepest overlap the pair can have.
//
// Every tick (collision_limit_frame, the hook's limit_frame):
//   q_m = the measured joints, q_c = the commanded ones (a PSM in position mode; hold and
//   disabled command no motion, so q_c = q_m; the assist sends its PSMs no other mode, and a
//   velocity command from elsewhere is checked at q_m only).
//   - every pair at or beyond the margin at q_c                       -> clear, nothing changed
//   - a pair under the margin at q_c, none under it at q_m            -> both PSMs' position
//     set-points scaled toward q_m, q = q_m + s (q_c - q_m) with the largest s found (bisection,
//     kCollisionScaleSteps) that keeps every pair at or beyond the margin: the arms stop at it;
//     their velocity feed-forward is scaled by s too (the joints past every capsule's body, the
//     jaw, move no part and keep their command: a held instrument still opens and closes)
//                                                                     -> kScaled
//   - a pair already under the margin at q_m: the command may go on only if it brings no pair
//     closer; else the PSMs hold q_m (s = 0)                         -> kScaled
//   - the configuration going out (after scaling) with a pair under the hard limit
//                                                                     -> kRefused: the
//     safety stage sends the safe state (every arm off), a controller fault that latches.
// The hand-over. Taking the needle from the other instrument brings the PSMs' wrists and jaws
// within millimetres of each other (the study's grasps: 1.5 to 2 mm of capsule clearance at best),
// so while the controller says a hand-over is under way (collision_set_handover: its own state,
// from the end of the insertion to the end of the extraction, core/assist) the PSM1-PSM2 pairs of
// with a part in kHandoverParts (a wrist or a jaw against anything of the other PSM: a jaw that
// reaches round the other instrument passes its shaft too) use handover_margin_m and
// handover_hard_limit_m instead; the shafts against each other and every region keep the margin
// and the hard limit. Outside a hand-over every pair uses those.
// Both outcomes other than clear are faults: the finding names the pair ("PSM1 shaft / PSM2
// jaws") and gives its distance at the configuration that was checked (q_c for a scaling, the
// outgoing one for a refusal); the assist publishes them as AssistFault kAssistFaultCollision
// (docs/ARCHITECTURE.md "Faults", docs/lcm.md). No allocation after collision_monitor_init.
#pragma once

#include <cstdint>
#include <string>

#include "core/model/model.h"
#include "core/robot/kinematics_memo.h"
#include "core/safety/command_safety.h"
#include "hal/hal.h"

namespace suture {

constexpr int kMaxCollisionRegions = 4;
constexpr int kMaxRegionPieces = 4;  // a box with an opening: the 4 boxes around the opening's prism
constexpr int kCollisionRegionNameLength = 24;
constexpr int kCollisionPartsLength = 64;
constexpr int kCollisionArms = 2;  // PSM1, PSM2
constexpr int kMaxCollisionPairs = kMaxCapsules * kMaxCapsules + kCollisionArms * kMaxCapsules * kMaxCollisionRegions;
constexpr int kCollisionScaleSteps = 12;              // s to 1/4096 of the tick's step
constexpr double kCollisionDistanceResolution = 1e-7;  // m, of a published distance
// The <collision> names of the parts that meet in a hand-over (either of a PSM1-PSM2 pair).
constexpr const char* kHandoverParts = "wrist,jaws";

enum class CollisionRegionKind : int32_t { kHalfSpace = 0, kBox = 1 };

// One forbidden region in the world frame.
struct CollisionRegionSettings {
  char name[kCollisionRegionNameLength] = {};
  CollisionRegionKind kind = CollisionRegionKind::kHalfSpace;
  // Half-space: the forbidden side of the plane through `point` with unit `normal` pointing out
  // of it, i.e. every x with (x - point) . normal < 0.
  Vec3 point = Vec3::Zero();
  Vec3 normal = Vec3::UnitZ();
  // Box: centred at `center`, axes the columns of `rotation`, half sizes `half_extents`.
  Vec3 center = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();
  Vec3 half_extents = Vec3::Zero();
  // Box only: an opening, a square prism along the box's own z axis through the whole box, of
  // this half width about the centre collision_set_opening gives (the selected stitch's zone);
  // the forbidden region is the box less the prism, the 4 boxes around it. 0: no opening.
  double opening_half_width = 0.0;
  // The capsule names it applies to, comma-separated ("shaft,wrist"), or "all".
  char parts[kCollisionPartsLength] = "all";
};

struct CollisionSettings {
  bool enabled = false;         // as /safety/collision/enabled (docs/ARCHITECTURE.md "Collision monitor")
  double margin_m = 0.003;      // a command is scaled to stop here
  double hard_limit_m = 0.001;  // under it: the safe state
  double handover_margin_m = 0.001;      // the kHandoverParts pairs in a hand-over (<= margin_m)
  double handover_hard_limit_m = 0.0;  // and their hard limit (<= handover_margin_m)
  int region_count = 0;
  CollisionRegionSettings region[kMaxCollisionRegions];
};

// A capsule in the world: the shape the narrow phase gets (libccd support callbacks).
struct WorldCapsule {
  Vec3 start = Vec3::Zero();
  Vec3 end = Vec3::Zero();
  double radius = 0.0;
};

struct WorldBox {
  Vec3 center = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();
  Vec3 half_extents = Vec3::Zero();
};

struct CollisionPair {
  int arm_a = 0, capsule_a = 0;  // arm index 0/1 (PSM1/PSM2) and capsule index in its model
  int arm_b = -1, capsule_b = -1;  // the other PSM's part, or -1 with region >= 0
  int region = -1;
  bool handover = false;  // PSM1-PSM2, a part in kHandoverParts
  char name[kCollisionPairNameLength] = {};
};

struct CollisionMonitorState {
  CollisionSettings settings;
  const RobotModel* model[kCollisionArms] = {};
  // Its own kinematics (the estimation's are this tick's measurement). The assist lends them to
  // the plausibility check's tool tips and the slave IK, which ask for the same q_c
  // (core/robot/kinematics_memo.h).
  KinematicsMemo kinematics[kCollisionArms];
  Pose base_in_world[kCollisionArms];
  int hal_arm[kCollisionArms] = {HAL_ARM_PSM1, HAL_ARM_PSM2};
  WorldBox box[kMaxCollisionRegions];
  // A box region's forbidden boxes: the box itself, or with its opening placed the (up to 4)
  // boxes around it; bound[r] a sphere around them all (centre, radius) for the cheap test.
  int piece_count[kMaxCollisionRegions] = {};
  WorldBox piece[kMaxCollisionRegions][kMaxRegionPieces];
  Vec3 piece_bound_center[kMaxCollisionRegions][kMaxRegionPieces];
  double piece_bound_radius[kMaxCollisionRegions][kMaxRegionPieces] = {};
  int pair_count = 0;
  CollisionPair pair[kMaxCollisionPairs];
  bool handover = false;  // collision_set_handover: the hand-over pairs use the hand-over limits
  WorldCapsule capsule[kCollisionArms][kMaxCapsules];  // scratch: the capsules of the last evaluation
  uint64_t narrow_phase_tests = 0;  // libccd calls so far (the bench checks that they ran)
  uint64_t bound_decisions = 0;     // pairs the closed-form bounds decided before libccd
  bool closed_form_bounds = true;   // false: libccd decides every pair (the tests' reference)
};

// Start-up: the pairs of the two PSMs' models (arm set order PSM1, PSM2), their mounts and the
// settings. false with *error when a region names a part that neither PSM has, the hard limit is
// above the margin (or the hand-over's above its margin, or that above the margin), or a PSM has
// no <collision>.
bool collision_monitor_init(CollisionMonitorState& monitor, const RobotModel& psm1, const Pose& psm1_base,
                            const RobotModel& psm2, const Pose& psm2_base, const CollisionSettings& settings,
                            std::string* error);

// Every tick before the safety stage (the assist: docs/ARCHITECTURE.md "Collision monitor"):
// centres the opening of every box region that has one on `center` (world; only its position
// across the box's z axis counts). Until the first call such a region is its whole box.
void collision_set_opening(CollisionMonitorState& monitor, const Vec3& center);

// Every tick before the safety stage: whether the controller is in a hand-over (its own state:
// the assist's assist_handover_phase). Until the first call, not.
void collision_set_handover(CollisionMonitorState& monitor, bool handover);

// The margin and the hard limit pair `p` is held to now (the hand-over's for a hand-over pair
// during one).
double collision_pair_margin(const CollisionMonitorState& monitor, int p);
double collision_pair_hard_limit(const CollisionMonitorState& monitor, int p);

// The hook for CommandLimits::collision (context = the state); nothing when not enabled.
CollisionMonitor collision_monitor_hook(CollisionMonitorState& monitor);

// CollisionMonitor::limit_frame: the rules above, on the PSMs of `out` (scaled in place).
CollisionOutcome collision_limit_frame(void* monitor, const hal_input_frame& in, hal_output_frame& out,
                                       CollisionFinding* finding);

// The signed distance of pair `p` with the capsules of `q` (each PSM's joints), by the bisection
// above. For tests and faults; no allocation.
double collision_pair_distance(CollisionMonitorState& monitor, int p, const JointVector q[kCollisionArms]);

// The running least signed distance of every pair at `q` (a record over many configurations,
// the study's per-trial figures): least[p] is lowered to pair p's distance where that is below
// it, else left. A pair is measured (bisection) only when it is under its record, so a
// configuration that changes no record costs the cheap tests and one narrow phase per near pair.
// Start each least[p] at a finite cap (the distance reported when a pair never came nearer).
void collision_lower_least_distances(CollisionMonitorState& monitor, const JointVector q[kCollisionArms],
                                     double least[kMaxCollisionPairs]);

// Whether every pair is at or beyond `threshold` at `q` (the narrow phase); *first_pair the
// first that is not, else -1.
bool collision_all_clear(CollisionMonitorState& monitor, const JointVector q[kCollisionArms], double threshold,
                         int* first_pair);

}  // namespace suture
