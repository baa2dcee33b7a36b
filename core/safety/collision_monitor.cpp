#include "core/safety/collision_monitor.h"

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <cstring>

#include <ccd/ccd.h>

#include "core/model/kinematics.h"
#include "core/safety/ccd_vec.h"
#include "core/safety/collision_bounds.h"

namespace suture {
namespace {

// What a libccd callback gets: a capsule or a box; `middle` is the interior point MPR starts
// its portal from.
struct CcdShape {
  const WorldCapsule* capsule;  // null: the box
  const WorldBox* box;
  Vec3 middle;
};


void shape_support(const void* object, const ccd_vec3_t* direction, ccd_vec3_t* support) {
  const CcdShape& s = *static_cast<const CcdShape*>(object);
  const Vec3 d = from_ccd(*direction);
  if (s.capsule) {
    const WorldCapsule& c = *s.capsule;
    const double n = d.norm();
    const Vec3& far_end = d.dot(c.end - c.start) > 0.0 ? c.end : c.start;
    to_ccd(n > 0.0 ? Vec3(far_end + (c.radius / n) * d) : far_end, support);
    return;
  }
  const WorldBox& b = *s.box;
  const Vec3 local = b.rotation.transpose() * d;
  const Vec3 corner(local.x() >= 0.0 ? b.half_extents.x() : -b.half_extents.x(),
                    local.y() >= 0.0 ? b.half_extents.y() : -b.half_extents.y(),
                    local.z() >= 0.0 ? b.half_extents.z() : -b.half_extents.z());
  to_ccd(b.center + b.rotation * corner, support);
}

void shape_center(const void* object, ccd_vec3_t* center) {
  to_ccd(static_cast<const CcdShape*>(object)->middle, center);
}

bool shapes_intersect(const CcdShape& a, const CcdShape& b) {
  ccd_t ccd;
  CCD_INIT(&ccd);
  ccd.support1 = shape_support;
  ccd.support2 = shape_support;
  ccd.center1 = shape_center;
  ccd.center2 = shape_center;
  ccd.max_iterations = 1000;
  ccd.mpr_tolerance = 1e-10;
  return ccdMPRIntersect(&a, &b, &ccd) == 1;
}

Vec3 capsule_middle(const WorldCapsule& c) { return 0.5 * (c.start + c.end); }
double capsule_reach(const WorldCapsule& c) { return 0.5 * (c.end - c.start).norm() + c.radius; }

bool name_listed(const char* list, const char* name) {
  if (!std::strcmp(list, "all")) return true;
  const size_t n = std::strlen(name);
  for (const char* s = list; *s;) {
    const char* comma = std::strchr(s, ',');
    const size_t len = comma ? static_cast<size_t>(comma - s) : std::strlen(s);
    if (len == n && !std::strncmp(s, name, n)) return true;
    if (!comma) break;
    s = comma + 1;
  }
  return false;
}

const char* kArmNames[kCollisionArms] = {"PSM1", "PSM2"};

void place_capsules(CollisionMonitorState& m, const JointVector q[kCollisionArms]) {
  for (int a = 0; a < kCollisionArms; ++a) {
    const RobotModel& model = *m.model[a];
    const ModelWorkspace& ws = kinematics_at(m.kinematics[a], model, q[a]);
    for (int k = 0; k < model.capsule_count; ++k) {
      const CollisionCapsule& c = model.capsule[k];
      const Pose body = m.base_in_world[a] * (c.body >= 0 ? ws.body_pose[c.body] : Pose::identity());
      m.capsule[a][k] = WorldCapsule{body * c.start, body * c.end, c.radius};
    }
  }
}

// Where the closed-form bounds (core/safety/collision_bounds.h) leave the answer to libccd: within
// 1 um of the threshold, far wider than the bounds' rounding (1e-15 m at these sizes) and MPR's
// tolerance (1e-10 m), so that outside it both give the same answer and the narrow phase is
// asked only where it was needed before.
constexpr double kBoundBand = 1e-6;

bool bound_decided(CollisionMonitorState& m, bool within) {
  ++m.bound_decisions;
  return within;
}

// Closed form: the lower end's signed height above the plane, less the radius.
double half_space_distance(const WorldCapsule& c, const CollisionRegionSettings& r) {
  const double ha = (c.start - r.point).dot(r.normal), hb = (c.end - r.point).dot(r.normal);
  return (ha < hb ? ha : hb) - c.radius;
}

// Whether capsule a (middle ma) has a signed distance to `box` under `threshold` (see pair_within);
// the box's bounding sphere first.
bool capsule_within_box(CollisionMonitorState& m, const WorldCapsule& a, const Vec3& ma, const WorldBox& box,
                        const Vec3& bound_center, double bound_radius, double threshold) {
  if ((bound_center - ma).norm() - capsule_reach(a) - bound_radius >= threshold) return false;
  const double sweep = a.radius + threshold;
  WorldBox shrunk = box;
  WorldCapsule swept{a.start, a.end, sweep};
  if (sweep < 0.0) {
    shrunk.half_extents.array() += sweep;
    if (!(shrunk.half_extents.minCoeff() > 0.0)) return false;
    swept.radius = 0.0;
  }
  // The swept capsule meets the box when the segment's signed distance to it is under the
  // swept radius; the closed-form bounds settle that unless it is within kBoundBand.
  const DistanceBounds d = segment_box_distance_bounds(a.start, a.end, shrunk.center, shrunk.rotation, shrunk.half_extents);
  if (m.closed_form_bounds && d.lower - swept.radius >= kBoundBand) return bound_decided(m, false);
  if (m.closed_form_bounds && d.upper - swept.radius < -kBoundBand) return bound_decided(m, true);
  ++m.narrow_phase_tests;
  return shapes_intersect(CcdShape{&swept, nullptr, ma}, CcdShape{nullptr, &shrunk, box.center});
}

// Whether pair p (capsules placed) has a signed distance under `threshold` (negative: the depth
// of an overlap). A capsule pair's signed distance is the distance of the two segments less both
// radii, so "under t" is the intersection of segment b with segment a swept by ra + rb + t. A
// capsule-box pair's is the segment's signed distance to the box less the radius; for t >= -ra the
// segment swept by ra + t meets the box, for t < -ra the bare segment meets the box shrunk by
// -(ra + t) on every side (a box's points deeper than e are the box of half sizes h - e). Both are
// exact down to the deepest overlap there is, -(ra + rb) or -(ra + the least half size).
bool pair_within(CollisionMonitorState& m, const CollisionPair& p, double threshold) {
  const WorldCapsule& a = m.capsule[p.arm_a][p.capsule_a];
  if (p.region >= 0 && m.settings.region[p.region].kind == CollisionRegionKind::kHalfSpace) {
    return half_space_distance(a, m.settings.region[p.region]) < threshold;
  }
  const Vec3 ma = capsule_middle(a);
  if (p.region < 0) {
    const WorldCapsule& b = m.capsule[p.arm_b][p.capsule_b];
    const double sweep = a.radius + b.radius + threshold;
    if (!(sweep > 0.0)) return false;
    const Vec3 mb = capsule_middle(b);
    if ((mb - ma).norm() - capsule_reach(a) - capsule_reach(b) >= threshold) return false;
    const DistanceBounds d = segment_segment_distance_bounds(a.start, a.end, b.start, b.end);
    if (m.closed_form_bounds && d.lower - sweep >= kBoundBand) return bound_decided(m, false);
    if (m.closed_form_bounds && d.upper - sweep < -kBoundBand) return bound_decided(m, true);
    ++m.narrow_phase_tests;
    const WorldCapsule swept{a.start, a.end, sweep}, segment{b.start, b.end, 0.0};
    return shapes_intersect(CcdShape{&swept, nullptr, ma}, CcdShape{&segment, nullptr, mb});
  }
  bool within = false;
  for (int k = 0; k < m.piece_count[p.region] && !within; ++k) {
    within = capsule_within_box(m, a, ma, m.piece[p.region][k], m.piece_bound_center[p.region][k],
                                m.piece_bound_radius[p.region][k], threshold);
  }
  return within;
}

// The deepest signed distance the pair can have (see pair_within).
double deepest_overlap(const CollisionMonitorState& m, const CollisionPair& p) {
  const WorldCapsule& a = m.capsule[p.arm_a][p.capsule_a];
  if (p.region < 0) return -(a.radius + m.capsule[p.arm_b][p.capsule_b].radius);
  double thickest = 0.0;  // of the pieces: the deepest a point can be in their union
  for (int k = 0; k < m.piece_count[p.region]; ++k) {
    thickest = std::fmax(thickest, m.piece[p.region][k].half_extents.minCoeff());
  }
  return -(a.radius + thickest);
}

// The pair's signed distance with the capsules placed: the bisection of the threshold over
// [deepest_overlap, upper]; `upper` is a distance expected at or beyond it (doubled if not).
double pair_distance(CollisionMonitorState& m, const CollisionPair& p, double upper) {
  const WorldCapsule& a = m.capsule[p.arm_a][p.capsule_a];
  if (p.region >= 0 && m.settings.region[p.region].kind == CollisionRegionKind::kHalfSpace) {
    return half_space_distance(a, m.settings.region[p.region]);
  }
  double lo = deepest_overlap(m, p);
  if (pair_within(m, p, lo)) return lo;
  double hi = upper > lo ? upper : lo + 1e-3;
  while (!pair_within(m, p, hi)) hi = lo + 2.0 * (hi - lo);
  while (hi - lo > kCollisionDistanceResolution) {
    const double mid = 0.5 * (lo + hi);
    if (pair_within(m, p, mid)) hi = mid;
    else lo = mid;
  }
  return 0.5 * (lo + hi);
}

bool all_clear_placed(CollisionMonitorState& m, double threshold, int* first_pair) {
  for (int i = 0; i < m.pair_count; ++i) {
    if (pair_within(m, m.pair[i], threshold)) {
      if (first_pair) *first_pair = i;
      return false;
    }
  }
  if (first_pair) *first_pair = -1;
  return true;
}

// Which of a pair's two thresholds, and its value now (a hand-over pair's are the hand-over's
// during one).
enum class Limit { kMargin, kHard };
double limit_of(const CollisionMonitorState& m, const CollisionPair& p, Limit limit) {
  const bool relieved = m.handover && p.handover;
  if (limit == Limit::kMargin) return relieved ? m.settings.handover_margin_m : m.settings.margin_m;
  return relieved ? m.settings.handover_hard_limit_m : m.settings.hard_limit_m;
}

// Every pair at or beyond its own threshold (capsules placed).
bool all_clear_of(CollisionMonitorState& m, Limit limit) {
  for (int i = 0; i < m.pair_count; ++i) {
    if (pair_within(m, m.pair[i], limit_of(m, m.pair[i], limit))) return false;
  }
  return true;
}

// The nearest pair under its own threshold (capsules placed), its distance and that threshold.
int nearest_pair_under_its(CollisionMonitorState& m, Limit limit, double* distance, double* threshold) {
  int nearest = -1;
  *distance = 0.0;
  *threshold = 0.0;
  for (int i = 0; i < m.pair_count; ++i) {
    const double t = limit_of(m, m.pair[i], limit);
    if (!pair_within(m, m.pair[i], t)) continue;
    const double d = pair_distance(m, m.pair[i], t);
    if (nearest < 0 || d < *distance) {
      nearest = i;
      *distance = d;
      *threshold = t;
    }
  }
  return nearest;
}

// q = q_m + s (q_c - q_m) for each PSM.
void blend(const JointVector measured[kCollisionArms], const JointVector commanded[kCollisionArms], double s,
           JointVector out[kCollisionArms]) {
  for (int a = 0; a < kCollisionArms; ++a) out[a] = measured[a] + s * (commanded[a] - measured[a]);
}

void fill_finding(CollisionFinding* f, CollisionOutcome outcome, const CollisionPair& p, double distance,
                  double threshold) {
  if (!f) return;
  f->outcome = outcome;
  std::snprintf(f->pair, sizeof f->pair, "%s", p.name);
  f->distance_m = distance;
  f->threshold_m = threshold;
}

void set_piece(CollisionMonitorState& m, int r, const WorldBox& piece) {
  const int k = m.piece_count[r]++;
  m.piece[r][k] = piece;
  m.piece_bound_center[r][k] = piece.center;
  m.piece_bound_radius[r][k] = piece.half_extents.norm();
}

void set_pieces_whole(CollisionMonitorState& m, int r) {
  m.piece_count[r] = 0;
  set_piece(m, r, m.box[r]);
}

// The box less the prism |x - cx| < w, |y - cy| < w (box axes, through the whole z extent): the
// slabs x < cx - w and x > cx + w over the whole y, and between them y < cy - w and y > cy + w.
// An empty piece is left out, so an opening off the box leaves the whole box.
void set_pieces_around_opening(CollisionMonitorState& m, int r, const Vec3& center_world) {
  const WorldBox& box = m.box[r];
  const double w = m.settings.region[r].opening_half_width;
  const Vec3 c = box.rotation.transpose() * (center_world - box.center);
  const Vec3 h = box.half_extents;
  m.piece_count[r] = 0;
  auto add = [&](double x0, double x1, double y0, double y1) {
    if (!(x1 - x0 > 1e-9) || !(y1 - y0 > 1e-9)) return;
    const Vec3 local_center(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
    const Vec3 half(0.5 * (x1 - x0), 0.5 * (y1 - y0), h.z());
    set_piece(m, r, WorldBox{box.center + box.rotation * local_center, box.rotation, half});
  };
  const double hole_x0 = std::fmax(-h.x(), std::fmin(h.x(), c.x() - w));
  const double hole_x1 = std::fmax(-h.x(), std::fmin(h.x(), c.x() + w));
  const double hole_y0 = std::fmax(-h.y(), std::fmin(h.y(), c.y() - w));
  const double hole_y1 = std::fmax(-h.y(), std::fmin(h.y(), c.y() + w));
  add(-h.x(), hole_x0, -h.y(), h.y());
  add(hole_x1, h.x(), -h.y(), h.y());
  add(hole_x0, hole_x1, -h.y(), hole_y0);
  add(hole_x0, hole_x1, hole_y1, h.y());
}

}  // namespace

bool collision_monitor_init(CollisionMonitorState& m, const RobotModel& psm1, const Pose& psm1_base,
                            const RobotModel& psm2, const Pose& psm2_base, const CollisionSettings& settings,
                            std::string* error) {
  m.settings = settings;
  m.model[0] = &psm1;
  m.model[1] = &psm2;
  m.base_in_world[0] = psm1_base;
  m.base_in_world[1] = psm2_base;
  m.pair_count = 0;
  m.narrow_phase_tests = 0;
  m.bound_decisions = 0;
  if (!settings.enabled) return true;
  if (!(settings.hard_limit_m <= settings.margin_m)) {
    *error = "/safety/collision: the hard limit is above the margin";
    return false;
  }
  if (!(settings.handover_margin_m <= settings.margin_m) ||
      !(settings.handover_hard_limit_m <= settings.handover_margin_m)) {
    *error = "/safety/collision: the hand-over margin is above the margin, or its hard limit above it";
    return false;
  }
  m.handover = false;
  for (int a = 0; a < kCollisionArms; ++a) {
    if (m.model[a]->capsule_count == 0) {
      *error = std::string(kArmNames[a]) + ": the URDF '" + m.model[a]->name +
               "' has no <collision>: the collision monitor has nothing to check";
      return false;
    }
  }
  auto add = [&](int arm_a, int capsule_a, int arm_b, int capsule_b, int region) {
    CollisionPair& p = m.pair[m.pair_count++];
    p.arm_a = arm_a;
    p.capsule_a = capsule_a;
    p.arm_b = arm_b;
    p.capsule_b = capsule_b;
    p.region = region;
    p.handover = region < 0 && (name_listed(kHandoverParts, m.model[arm_a]->capsule[capsule_a].name) ||
                                name_listed(kHandoverParts, m.model[arm_b]->capsule[capsule_b].name));
    if (region >= 0) {
      std::snprintf(p.name, sizeof p.name, "%s %s / %s", kArmNames[arm_a], m.model[arm_a]->capsule[capsule_a].name,
                    settings.region[region].name);
    } else {
      std::snprintf(p.name, sizeof p.name, "%s %s / %s %s", kArmNames[arm_a], m.model[arm_a]->capsule[capsule_a].name,
                    kArmNames[arm_b], m.model[arm_b]->capsule[capsule_b].name);
    }
  };
  for (int i = 0; i < psm1.capsule_count; ++i) {
    for (int j = 0; j < psm2.capsule_count; ++j) add(0, i, 1, j, -1);
  }
  for (int r = 0; r < settings.region_count; ++r) {
    const CollisionRegionSettings& region = settings.region[r];
    if (region.kind == CollisionRegionKind::kHalfSpace && !(std::fabs(region.normal.norm() - 1.0) < 1e-6)) {
      *error = std::string("/safety/collision/") + region.name + ": the normal is not a unit vector";
      return false;
    }
    if (region.kind == CollisionRegionKind::kBox && !(region.opening_half_width >= 0.0)) {
      *error = std::string("/safety/collision/") + region.name + ": the opening's half width is negative";
      return false;
    }
    m.box[r] = WorldBox{region.center, region.rotation, region.half_extents};
    set_pieces_whole(m, r);
    int applied = 0;
    for (int a = 0; a < kCollisionArms; ++a) {
      for (int k = 0; k < m.model[a]->capsule_count; ++k) {
        if (!name_listed(region.parts, m.model[a]->capsule[k].name)) continue;
        add(a, k, -1, -1, r);
        ++applied;
      }
    }
    if (applied == 0) {
      *error = std::string("/safety/collision/") + region.name + "/parts: '" + region.parts +
               "' names no <collision> of the PSMs";
      return false;
    }
  }
  return true;
}

void collision_set_opening(CollisionMonitorState& m, const Vec3& center) {
  for (int r = 0; r < m.settings.region_count; ++r) {
    const CollisionRegionSettings& region = m.settings.region[r];
    if (region.kind != CollisionRegionKind::kBox || !(region.opening_half_width > 0.0)) continue;
    set_pieces_around_opening(m, r, center);
  }
}

void collision_set_handover(CollisionMonitorState& m, bool handover) { m.handover = handover; }

double collision_pair_margin(const CollisionMonitorState& m, int p) { return limit_of(m, m.pair[p], Limit::kMargin); }

double collision_pair_hard_limit(const CollisionMonitorState& m, int p) { return limit_of(m, m.pair[p], Limit::kHard); }

CollisionMonitor collision_monitor_hook(CollisionMonitorState& m) {
  CollisionMonitor hook;
  if (!m.settings.enabled) return hook;
  hook.context = &m;
  hook.limit_frame = collision_limit_frame;
  return hook;
}

bool collision_all_clear(CollisionMonitorState& m, const JointVector q[kCollisionArms], double threshold,
                         int* first_pair) {
  place_capsules(m, q);
  return all_clear_placed(m, threshold, first_pair);
}

void collision_lower_least_distances(CollisionMonitorState& m, const JointVector q[kCollisionArms],
                                     double least[kMaxCollisionPairs]) {
  place_capsules(m, q);
  for (int p = 0; p < m.pair_count; ++p) {
    if (pair_within(m, m.pair[p], least[p])) least[p] = std::fmin(least[p], pair_distance(m, m.pair[p], least[p]));
  }
}

double collision_pair_distance(CollisionMonitorState& m, int p, const JointVector q[kCollisionArms]) {
  place_capsules(m, q);
  return pair_distance(m, m.pair[p], 1e-2);
}

CollisionOutcome collision_limit_frame(void* context, const hal_input_frame& in, hal_output_frame& out,
                                       CollisionFinding* finding) {
  CollisionMonitorState& m = *static_cast<CollisionMonitorState*>(context);
  JointVector measured[kCollisionArms], commanded[kCollisionArms];
  bool moving[kCollisionArms];
  for (int a = 0; a < kCollisionArms; ++a) {
    const int dof = m.model[a]->dof;
    const hal_arm_input& arm_in = in.arm[m.hal_arm[a]];
    const hal_arm_output& arm_out = out.arm[m.hal_arm[a]];
    moving[a] = arm_out.mode == HAL_MODE_POSITION;
    measured[a].resize(dof);
    commanded[a].resize(dof);
    for (int i = 0; i < dof; ++i) {
      measured[a][i] = arm_in.position[i];
      commanded[a][i] = moving[a] ? arm_out.position[i] : arm_in.position[i];
    }
  }
  place_capsules(m, commanded);
  if (all_clear_of(m, Limit::kMargin)) return CollisionOutcome::kClear;

  // Under its margin at q_c: which pair, how far (for the fault), then the largest safe s.
  double d_commanded = 0.0, margin_commanded = 0.0;
  const int worst = nearest_pair_under_its(m, Limit::kMargin, &d_commanded, &margin_commanded);
  double s = 0.0;
  JointVector q[kCollisionArms];
  place_capsules(m, measured);
  if (all_clear_of(m, Limit::kMargin)) {
    double lo = 0.0, hi = 1.0;  // clear at lo, not at hi
    for (int step = 0; step < kCollisionScaleSteps; ++step) {
      const double mid = 0.5 * (lo + hi);
      blend(measured, commanded, mid, q);
      place_capsules(m, q);
      if (all_clear_of(m, Limit::kMargin)) lo = mid;
      else hi = mid;
    }
    s = lo;
  } else {
    // Already inside a margin: the command may go on if no pair under its margin at q_c is
    // closer there than at q_m.
    double after[kMaxCollisionPairs];
    place_capsules(m, commanded);
    for (int i = 0; i < m.pair_count; ++i) {
      const double t = limit_of(m, m.pair[i], Limit::kMargin);
      after[i] = pair_within(m, m.pair[i], t) ? pair_distance(m, m.pair[i], t) : INFINITY;
    }
    place_capsules(m, measured);
    bool closer = false;
    for (int i = 0; i < m.pair_count && !closer; ++i) {
      const double t = limit_of(m, m.pair[i], Limit::kMargin);
      closer = after[i] < t && after[i] < pair_distance(m, m.pair[i], t) - kCollisionDistanceResolution;
    }
    s = closer ? 0.0 : 1.0;
  }
  blend(measured, commanded, s, q);
  place_capsules(m, q);
  double d_out = 0.0, hard = 0.0;
  const int under_hard = nearest_pair_under_its(m, Limit::kHard, &d_out, &hard);
  if (under_hard >= 0) {
    fill_finding(finding, CollisionOutcome::kRefused, m.pair[under_hard], d_out, hard);
    return CollisionOutcome::kRefused;
  }
  for (int a = 0; a < kCollisionArms; ++a) {
    if (!moving[a]) continue;
    hal_arm_output& arm_out = out.arm[m.hal_arm[a]];
    // A joint past every capsule's body in the serial chain (the jaw: its capsule hangs from the
    // wrist) moves no part: its command goes out as sent, so an instrument held at a margin can
    // still open and close (held with the rest, PSM2 at the hand-over margin could not let go of
    // the needle to regrasp).
    int moves_parts = 0;
    for (int c = 0; c < m.model[a]->capsule_count; ++c) moves_parts = std::max(moves_parts, m.model[a]->capsule[c].body + 1);
    for (int i = 0; i < moves_parts && i < m.model[a]->dof; ++i) {
      arm_out.position[i] = q[a][i];
      arm_out.velocity[i] *= s;
    }
  }
  fill_finding(finding, CollisionOutcome::kScaled, m.pair[worst < 0 ? 0 : worst], d_commanded, margin_commanded);
  return CollisionOutcome::kScaled;
}

}  // namespace suture
