// The simulated HAL backend "sim" (sim_hal/), driven through hal_methods like the control loop
// drives it: arm dynamics against core/model, joint servos, the scripted operator, tick-exact
// fault injection, determinism, and no allocation on the tick.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <initializer_list>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/urdf_loader.h"
#include "core/robot/arm_set.h"
#include "hal/hal.h"
#include "sim_hal/sim_backend.h"
#include "test/support/alloc_counter.h"

namespace {

using suture::JointMatrix;
using suture::JointVector;
using suture::Pose;
using suture::RobotModel;
using suture::Vec3;
using suture::Vec6;
using namespace suture::sim;

constexpr int64_t kPeriodNs = 1000000;  // 1 kHz, the default loop rate
constexpr double kPeriodS = 1e-3;

std::string urdf_path(int arm) {
  const char* file = arm == HAL_ARM_MTMR ? "mtmr.urdf" : arm == HAL_ARM_MTML ? "mtml.urdf" : "psm_lnd.urdf";
  return std::string(SUTURE_SOURCE_DIR) + "/config/urdf/" + file;
}

// The shipped configuration's arms (config/default.json), only those asked for.
SimBackendConfig make_config(std::initializer_list<int> arms) {
  SimBackendConfig config = default_sim_backend_config();
  const double base_x[HAL_ARM_COUNT] = {0.18, -0.18, 0.1, -0.1};
  for (int a : arms) {
    SimArmSetup& arm = config.arms[a];
    arm.present = true;
    std::snprintf(arm.urdf, sizeof arm.urdf, "%s", urdf_path(a).c_str());
    arm.base_position_m[0] = base_x[a];
  }
  return config;
}

RobotModel load_model(int arm) {
  RobotModel model;
  suture::LoadError error;
  EXPECT_TRUE(suture::load_urdf(urdf_path(arm).c_str(), &model, &error)) << error.message;
  return model;  // base axes = world axes in these tests (no mount rotation): gravity as is
}

JointVector to_vector(const hal_arm_input& in) {
  JointVector q(in.axis_count);
  for (int i = 0; i < in.axis_count; ++i) q[i] = in.position[i];
  return q;
}

// One backend opened through hal_methods, closed at the end of the test.
class SimHal {
 public:
  explicit SimHal(const SimBackendConfig& config) {
    hal_error error{};
    const int rc = sim_hal_methods.open(&config, &backend_, &error);
    EXPECT_EQ(rc, 0) << error.message;
  }
  ~SimHal() {
    if (backend_) sim_hal_methods.close(backend_);
  }
  SimHal(const SimHal&) = delete;
  SimHal& operator=(const SimHal&) = delete;

  bool ok() const { return backend_ != nullptr; }
  SimBackend& sim() { return *sim_backend(backend_); }
  hal_input_frame read() {
    hal_input_frame in;
    std::memset(&in, 0, sizeof in);
    EXPECT_EQ(sim_hal_methods.read(backend_, &in), 0);
    return in;
  }
  void write(const hal_output_frame& out) { EXPECT_EQ(sim_hal_methods.write(backend_, &out), 0); }
  int64_t now() { return sim_hal_methods.now_ns(backend_); }
  void sleep_until(int64_t t) { sim_hal_methods.sleep_until(backend_, t); }
  // Sleeps to the next multiple of the period, as the loop does.
  void next_tick() { sleep_until((now() / kPeriodNs + 1) * kPeriodNs); }
  hal_fault_report faults() {
    hal_fault_report report{};
    sim_hal_methods.faults(backend_, &report);
    return report;
  }

 private:
  hal_backend* backend_ = nullptr;
};

hal_output_frame disabled_output() {
  hal_output_frame out;
  std::memset(&out, 0, sizeof out);
  return out;
}

// The MTM command that floats the arm: effort = g(q) of the arm's own model, gripper undriven.
void gravity_compensation(const RobotModel& model, suture::ModelWorkspace& ws, const hal_arm_input& in,
                          hal_arm_output& out) {
  JointVector g;
  suture::gravity_torques(model, ws, to_vector(in), g);
  out.mode = HAL_MODE_EFFORT;
  out.amplifier_enable = 1;
  for (int i = 0; i < model.dof; ++i) out.effort[i] = g[i];
  out.effort[HAL_MTM_GRIPPER_AXIS] = 0.0;
}

// A pose of the MTM away from singularities and limits.
JointVector mtm_test_pose() {
  JointVector q(8);
  q << 0.2, 0.3, -0.2, 0.5, 0.3, 0.1, 0.2, 0.3;
  return q;
}

// --------------------------------------------------------------------------------------------
TEST(SimHal, MethodTableIsComplete) {
  EXPECT_EQ(sim_hal_methods.version, HAL_INTERFACE_VERSION);
  EXPECT_STREQ(sim_hal_methods.name, "sim");
  EXPECT_NE(sim_hal_methods.open, nullptr);
  EXPECT_NE(sim_hal_methods.read, nullptr);
  EXPECT_NE(sim_hal_methods.write, nullptr);
  EXPECT_NE(sim_hal_methods.now_ns, nullptr);
  EXPECT_NE(sim_hal_methods.sleep_until, nullptr);
  EXPECT_NE(sim_hal_methods.faults, nullptr);
  EXPECT_NE(sim_hal_methods.close, nullptr);
}

TEST(SimHal, OpenReportsABadUrdf) {
  SimBackendConfig config = make_config({HAL_ARM_PSM1});
  std::snprintf(config.arms[HAL_ARM_PSM1].urdf, sizeof config.arms[HAL_ARM_PSM1].urdf, "/nonexistent.urdf");
  hal_backend* backend = nullptr;
  hal_error error{};
  EXPECT_EQ(sim_hal_methods.open(&config, &backend, &error), -1);
  EXPECT_NE(std::string(error.message).find("PSM1"), std::string::npos) << error.message;
}

TEST(SimHal, FrameShapeAndClock) {
  SimHal hal(make_config({HAL_ARM_MTMR, HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  EXPECT_EQ(hal.now(), 0);
  hal_input_frame in = hal.read();
  EXPECT_EQ(in.sequence, 1u);
  EXPECT_EQ(in.timestamp_ns, 0);
  EXPECT_EQ(in.arm[HAL_ARM_MTMR].present, 1);
  EXPECT_EQ(in.arm[HAL_ARM_MTMR].axis_count, 8);
  EXPECT_EQ(in.arm[HAL_ARM_MTML].present, 0);
  EXPECT_EQ(in.arm[HAL_ARM_PSM1].axis_count, 7);
  EXPECT_DOUBLE_EQ(in.arm[HAL_ARM_PSM1].position[2], 0.10);  // the default insertion
  EXPECT_EQ(in.trocar[0].valid, 1);  // PSM1 present, no world: reads zero
  EXPECT_EQ(in.trocar[1].valid, 0);  // PSM2 absent
  hal.sleep_until(3 * kPeriodNs + 123);  // off the sub-step grid: lands on the deadline anyway
  EXPECT_EQ(hal.now(), 3 * kPeriodNs + 123);
  in = hal.read();
  EXPECT_EQ(in.sequence, 2u);
  EXPECT_EQ(in.timestamp_ns, 3 * kPeriodNs + 123);
  hal.sleep_until(0);  // in the past: returns at once
  EXPECT_EQ(hal.now(), 3 * kPeriodNs + 123);
}

// --------------------------------------------------------------------------------------------
// A free MTM under gravity compensation (effort = g(q) of core/model from the measured, noisy
// positions, 1 kHz, zero-order hold between ticks) stays where it was put. MTMR is mounted tilted
// (roll 0.1, pitch -0.2, yaw 0.3 rad): its compensation uses gravity in its base, R^T g_world,
// as the backend's arm does. Bound: 0.1 mrad on any joint over 2 s. Compensating MTMR with the
// world's gravity instead (ignoring the mount) lets it drift far beyond that.
double gravity_compensated_drift(bool use_mount_gravity) {
  SimBackendConfig config = make_config({HAL_ARM_MTMR, HAL_ARM_MTML});
  const double rpy[3] = {0.1, -0.2, 0.3};
  for (int k = 0; k < 3; ++k) config.arms[HAL_ARM_MTMR].base_rpy_rad[k] = rpy[k];
  for (int a : {HAL_ARM_MTMR, HAL_ARM_MTML}) config.arms[a].params.position_noise = 1e-5;
  SimHal hal(config);
  if (!hal.ok()) return NAN;
  const JointVector q0 = mtm_test_pose();
  const int mtms[] = {HAL_ARM_MTMR, HAL_ARM_MTML};
  RobotModel models[2] = {load_model(HAL_ARM_MTMR), load_model(HAL_ARM_MTML)};
  if (use_mount_gravity) {
    models[0].gravity_base = suture::rotation_from_rpy(rpy).transpose() * Vec3(0.0, 0.0, -9.81);
  }
  suture::ModelWorkspace ws;
  for (int m = 0; m < 2; ++m) hal.sim().set_arm_state(mtms[m], q0, JointVector::Zero(8));
  hal.sim().scripted_operator().set_gripper(Hand::kRight, q0[7]);
  hal.sim().scripted_operator().set_gripper(Hand::kLeft, q0[7]);

  double drift = 0.0;
  for (int tick = 0; tick < 2000; ++tick) {
    const hal_input_frame in = hal.read();
    hal_output_frame out = disabled_output();
    out.sequence = in.sequence;
    for (int m = 0; m < 2; ++m) gravity_compensation(models[m], ws, in.arm[mtms[m]], out.arm[mtms[m]]);
    hal.write(out);
    hal.next_tick();
    for (int m = 0; m < 2; ++m) {
      for (int i = 0; i < 8; ++i) drift = std::max(drift, std::fabs(hal.sim().arm(mtms[m]).position()[i] - q0[i]));
    }
  }
  return drift;
}

TEST(SimHalMtm, GravityCompensatedArmStaysStill) {
  constexpr double kDriftBoundRad = 1e-4;
  const double drift = gravity_compensated_drift(true);
  const double wrong_gravity_drift = gravity_compensated_drift(false);
  std::printf("[ measured ] gravity-compensated MTM drift over 2 s: %.3g rad (bound %.3g); ignoring the mount: "
              "%.3g rad\n", drift, kDriftBoundRad, wrong_gravity_drift);
  EXPECT_LT(drift, kDriftBoundRad);
  EXPECT_GT(wrong_gravity_drift, 10.0 * kDriftBoundRad);
}

// The MTM with its gripper joint locked at q_gripper: a 7-joint model whose last body carries
// the gripper's inertia, folded in as a rigid part of the wrist roll link.
RobotModel lock_gripper(const RobotModel& full, double q_gripper) {
  RobotModel locked = full;
  const int g = HAL_MTM_GRIPPER_AXIS, roll = g - 1;
  locked.dof = g;
  // The gripper body's frame in the roll body's frame at q_gripper.
  Pose in_roll = full.joint_origin[g];
  in_roll.R = in_roll.R * Eigen::AngleAxisd(q_gripper, full.axis[g]).toRotationMatrix();
  const suture::BodyInertia& a = full.body[roll];
  const suture::BodyInertia& b = full.body[g];
  const double mass = a.mass + b.mass;
  const Vec3 cb = in_roll * b.com;
  const Vec3 com = (a.mass * a.com + b.mass * cb) / mass;
  auto shifted = [](double m, const Vec3& d) {
    return suture::Mat3(m * (d.squaredNorm() * suture::Mat3::Identity() - d * d.transpose()));
  };
  suture::BodyInertia& merged = locked.body[roll];
  merged.mass = mass;
  merged.com = com;
  merged.inertia_about_com = a.inertia_about_com + shifted(a.mass, a.com - com) +
                             in_roll.R * b.inertia_about_com * in_roll.R.transpose() + shifted(b.mass, cb - com);
  return locked;
}

// Uncompensated (amplifiers off) the MTM falls as core/model predicts: from rest, the first
// sub-step's velocity change is dt * forward_dynamics(q, 0, 0), to 1e-9 of the largest
// acceleration. Friction is off here, so the equation is exactly the model's; and as the
// operator's fingers hold the gripper (it is prescribed, not free), the model is the arm with
// its gripper joint locked. (With the gripper free the wrist would differ: the 10 g gripper on
// the light wrist roll link swings hard.)
TEST(SimHalMtm, UncompensatedArmFallsAsTheModelPredicts) {
  SimBackendConfig config = make_config({HAL_ARM_MTMR});
  config.arms[HAL_ARM_MTMR].params.friction_scale = 0.0;
  SimHal hal(config);
  ASSERT_TRUE(hal.ok());
  const JointVector q0 = mtm_test_pose();
  hal.sim().set_arm_state(HAL_ARM_MTMR, q0, JointVector::Zero(8));
  hal.sim().scripted_operator().set_gripper(Hand::kRight, q0[7]);

  const RobotModel locked = lock_gripper(load_model(HAL_ARM_MTMR), q0[HAL_MTM_GRIPPER_AXIS]);
  suture::ModelWorkspace ws;
  JointVector predicted;
  const JointVector q7 = q0.head<7>();
  suture::forward_dynamics(locked, ws, q7, JointVector::Zero(7), JointVector::Zero(7), predicted);

  const int64_t dt_ns = hal.sim().substep_ns();
  hal.sim().advance_to(dt_ns);
  const JointVector qdd = hal.sim().arm(HAL_ARM_MTMR).velocity() / (dt_ns * 1e-9);
  const double scale = predicted.cwiseAbs().maxCoeff();
  for (int i = 0; i < 7; ++i) {
    EXPECT_NEAR(qdd[i], predicted[i], 1e-9 * scale) << "joint " << i;
  }
  EXPECT_EQ(qdd[HAL_MTM_GRIPPER_AXIS], 0.0);
  std::printf("[ measured ] first-step qdd vs forward_dynamics: max |diff| %.3g of max |qdd| %.3g rad/s^2\n",
              (qdd.head<7>() - predicted).cwiseAbs().maxCoeff(), scale);
}

// With its friction, the disabled MTM still falls the way gravity pulls: after 0.2 s each joint
// with a significant predicted acceleration has moved in its direction, and the handle is lower.
TEST(SimHalMtm, DisabledArmFallsUnderGravity) {
  SimHal hal(make_config({HAL_ARM_MTMR}));
  ASSERT_TRUE(hal.ok());
  const JointVector q0 = mtm_test_pose();
  hal.sim().set_arm_state(HAL_ARM_MTMR, q0, JointVector::Zero(8));
  hal.sim().scripted_operator().set_gripper(Hand::kRight, q0[7]);
  const double z0 = hal.sim().arm(HAL_ARM_MTMR).tip_pose_world().p.z();

  RobotModel model = load_model(HAL_ARM_MTMR);
  suture::ModelWorkspace ws;
  JointVector predicted;
  suture::forward_dynamics(model, ws, q0, JointVector::Zero(8), JointVector::Zero(8), predicted);

  for (int tick = 0; tick < 200; ++tick) {
    hal.read();
    hal.write(disabled_output());
    hal.next_tick();
  }
  const JointVector q = hal.sim().arm(HAL_ARM_MTMR).position();
  const double scale = predicted.head<7>().cwiseAbs().maxCoeff();
  for (int i = 0; i < 7; ++i) {
    if (std::fabs(predicted[i]) < 0.1 * scale) continue;
    EXPECT_GT((q[i] - q0[i]) * predicted[i], 0.0) << "joint " << i << " moved against gravity";
  }
  EXPECT_LT(hal.sim().arm(HAL_ARM_MTMR).tip_pose_world().p.z(), z0 - 0.005);
}

// The operator's hand force moves the floating MTM handle in the force's direction: after
// 50 ms the handle displacement has a positive projection on the force and lies within 60 deg
// of it (the arm's mobility is not isotropic, so not exactly along it).
TEST(SimHalMtm, HandForceMovesTheHandleAlongTheForce) {
  const Vec3 directions[] = {Vec3::UnitX(), -Vec3::UnitX(), Vec3::UnitY(), -Vec3::UnitY(), Vec3::UnitZ(),
                             -Vec3::UnitZ()};
  RobotModel model = load_model(HAL_ARM_MTMR);
  suture::ModelWorkspace ws;
  for (const Vec3& direction : directions) {
    SimHal hal(make_config({HAL_ARM_MTMR}));
    ASSERT_TRUE(hal.ok());
    const JointVector q0 = mtm_test_pose();
    hal.sim().set_arm_state(HAL_ARM_MTMR, q0, JointVector::Zero(8));
    hal.sim().scripted_operator().set_gripper(Hand::kRight, q0[7]);
    const Vec3 p0 = hal.sim().arm(HAL_ARM_MTMR).tip_pose_world().p;
    hal.sim().scripted_operator().apply_hand_wrench(Hand::kRight, 2.0 * direction, Vec3::Zero());
    for (int tick = 0; tick < 50; ++tick) {
      const hal_input_frame in = hal.read();
      hal_output_frame out = disabled_output();
      gravity_compensation(model, ws, in.arm[HAL_ARM_MTMR], out.arm[HAL_ARM_MTMR]);
      hal.write(out);
      hal.next_tick();
    }
    const Vec3 moved = hal.sim().arm(HAL_ARM_MTMR).tip_pose_world().p - p0;
    const double cosine = moved.dot(direction) / moved.norm();
    std::printf("[ measured ] hand force along (%+.0f %+.0f %+.0f): moved %.2f mm, cos %.2f\n", direction.x(),
                direction.y(), direction.z(), moved.norm() * 1e3, cosine);
    EXPECT_GT(moved.dot(direction), 1e-3);
    EXPECT_GT(cosine, 0.5);
  }
}

// The hand as a spring-damper: the handle follows a minimum-jerk move of the hand's target.
TEST(SimHalMtm, HandFollowsAScriptedTrajectory) {
  SimHal hal(make_config({HAL_ARM_MTMR}));
  ASSERT_TRUE(hal.ok());
  RobotModel model = load_model(HAL_ARM_MTMR);
  suture::ModelWorkspace ws;
  const JointVector q0 = mtm_test_pose();
  hal.sim().set_arm_state(HAL_ARM_MTMR, q0, JointVector::Zero(8));
  ScriptedOperator& hand = hal.sim().scripted_operator();
  hand.set_gripper(Hand::kRight, q0[7]);
  hand.grab_handle(Hand::kRight);
  const Pose start = hal.sim().arm(HAL_ARM_MTMR).tip_pose_world();
  Pose goal = start;
  goal.p += Vec3(0.02, -0.01, 0.015);
  hand.move_hand_to(Hand::kRight, goal, 0.5, 100 * kPeriodNs);
  for (int tick = 0; tick < 1000; ++tick) {
    const hal_input_frame in = hal.read();
    hal_output_frame out = disabled_output();
    gravity_compensation(model, ws, in.arm[HAL_ARM_MTMR], out.arm[HAL_ARM_MTMR]);
    hal.write(out);
    hal.next_tick();
  }
  EXPECT_TRUE(hand.grips(Hand::kRight));
  const Pose end = hal.sim().arm(HAL_ARM_MTMR).tip_pose_world();
  std::printf("[ measured ] hand trajectory: 26.9 mm move, final error %.2f mm\n", (end.p - goal.p).norm() * 1e3);
  EXPECT_LT((end.p - goal.p).norm(), 1e-3);
  EXPECT_GT((end.p - start.p).norm(), 0.02);
}

TEST(SimHalMtm, GripperFollowsTheOperatorAsAFirstOrderLag) {
  SimHal hal(make_config({HAL_ARM_MTMR}));
  ASSERT_TRUE(hal.ok());
  const double tau = hal.sim().config().arms[HAL_ARM_MTMR].params.prescribed_time_constant_s;
  hal.sim().scripted_operator().set_gripper(Hand::kRight, 0.8, 10 * kPeriodNs);
  for (int tick = 0; tick <= 10 + static_cast<int>(std::lround(tau / kPeriodS)); ++tick) {
    const hal_input_frame in = hal.read();
    if (tick <= 10) {
      EXPECT_DOUBLE_EQ(in.arm[HAL_ARM_MTMR].position[HAL_MTM_GRIPPER_AXIS], 0.0) << tick;
    }
    if (tick == 10 + std::lround(tau / kPeriodS)) {
      // One time constant after the step: 1 - 1/e of the way.
      EXPECT_NEAR(in.arm[HAL_ARM_MTMR].position[HAL_MTM_GRIPPER_AXIS], 0.8 * (1.0 - std::exp(-1.0)), 1e-9);
      EXPECT_GT(in.arm[HAL_ARM_MTMR].velocity[HAL_MTM_GRIPPER_AXIS], 0.0);
      EXPECT_EQ(in.arm[HAL_ARM_MTMR].effort[HAL_MTM_GRIPPER_AXIS], 0.0);  // not driven
    }
    hal.next_tick();
  }
}

// --------------------------------------------------------------------------------------------
// The PSM's joint servos (the reference stack's P/D gains, effort-limited, through the arm's
// dynamics) track a step with a limited bandwidth. Steps small enough not to saturate.
struct StepCase {
  int axis;
  double step;
  double max_rise_s, max_settle_s;  // stated bounds for the real arm (with friction)
};

const StepCase kStepCases[] = {
    {0, 0.02, 0.13, 0.25},    // outer yaw: 20 mrad (2.4 N m, under the 3.3 N m limit)
    {2, 0.001, 0.12, 0.20},   // insertion: 1 mm (6 N, under 9.9 N)
    {4, 0.03, 0.05, 0.08},    // wrist pitch: 30 mrad (0.18 N m, under 0.3 N m)
};

struct StepResponse {
  double rise_s = NAN, settle_s = NAN, overshoot = 0.0;
};

// 10-90 % rise time, 5 % settling time, overshoot of a sampled step response.
StepResponse measure_step(const std::vector<double>& y, double y0, double step, double dt) {
  StepResponse r;
  double t10 = NAN, t90 = NAN;
  for (size_t k = 0; k < y.size(); ++k) {
    const double x = (y[k] - y0) / step;
    if (std::isnan(t10) && x >= 0.1) t10 = k * dt;
    if (std::isnan(t90) && x >= 0.9) t90 = k * dt;
    r.overshoot = std::max(r.overshoot, x - 1.0);
    if (std::fabs(x - 1.0) > 0.05) r.settle_s = (k + 1) * dt;
  }
  r.rise_s = t90 - t10;
  return r;
}

// The linear joint I qdd + D qd + K (q - 1) = 0 from rest, integrated finely.
StepResponse linear_step(double inertia, double damping, double stiffness, double duration) {
  const double dt = 1e-6;
  double q = 0.0, qd = 0.0;
  std::vector<double> y;
  for (double t = 0.0; t < duration; t += dt) {
    const double qdd = (stiffness * (1.0 - q) - damping * qd) / inertia;
    qd += dt * qdd;
    q += dt * qd;
    y.push_back(q);
  }
  return measure_step(y, 0.0, 1.0, dt);
}

struct StepRun {
  StepResponse got, linear;
};

// Holds PSM1 at its start pose in POSITION mode, steps one axis, samples it every tick for 1 s.
// `linear` is the prediction of the joint alone: I = M_ii + armature, D = Kd + b, K = Kp.
StepRun run_step(const StepCase& c, double friction_scale) {
  SimBackendConfig config = make_config({HAL_ARM_PSM1});
  config.arms[HAL_ARM_PSM1].params.friction_scale = friction_scale;
  SimHal hal(config);
  StepRun run;
  if (!hal.ok()) return run;
  const ArmSimParams& params = hal.sim().config().arms[HAL_ARM_PSM1].params;
  hal_input_frame in = hal.read();
  hal_output_frame out = disabled_output();
  hal_arm_output& cmd = out.arm[HAL_ARM_PSM1];
  cmd.mode = HAL_MODE_POSITION;
  cmd.amplifier_enable = 1;
  for (int i = 0; i < 7; ++i) cmd.position[i] = in.arm[HAL_ARM_PSM1].position[i];
  const double y0 = cmd.position[c.axis];
  RobotModel model = load_model(HAL_ARM_PSM1);
  suture::ModelWorkspace ws;
  JointMatrix M;
  suture::mass_matrix(model, ws, to_vector(in.arm[HAL_ARM_PSM1]), M);
  run.linear = linear_step(M(c.axis, c.axis) + params.armature[c.axis],
                           params.servo_kd[c.axis] + friction_scale * model.damping[c.axis], params.servo_kp[c.axis], 1.0);

  cmd.position[c.axis] += c.step;
  std::vector<double> y{y0};  // y[k]: the position k periods after the step
  for (int tick = 0; tick < 1000; ++tick) {
    hal.write(out);
    hal.next_tick();
    in = hal.read();
    y.push_back(in.arm[HAL_ARM_PSM1].position[c.axis]);
    EXPECT_LE(std::fabs(in.arm[HAL_ARM_PSM1].effort[c.axis]), model.effort_max[c.axis] + 1e-9);
  }
  run.got = measure_step(y, y0, c.step, kPeriodS);
  std::printf("[ measured ] PSM axis %d step %g, friction x%g: rise %.1f ms (linear joint %.1f), 5%% settling "
              "%.1f ms (linear joint %.1f), overshoot %.2f %%\n",
              c.axis, c.step, friction_scale, run.got.rise_s * 1e3, run.linear.rise_s * 1e3, run.got.settle_s * 1e3,
              run.linear.settle_s * 1e3, run.got.overshoot * 100.0);
  return run;
}

// Without friction the simulated servo is the linear joint: rise and settling within 10 %
// (plus one sample) of its prediction; the coupling to the other joints and the sampling of
// the command at 1 kHz account for the rest.
TEST(SimHalPsm, FrictionlessServoStepMatchesTheLinearJoint) {
  for (const StepCase& c : kStepCases) {
    const StepRun run = run_step(c, 0.0);
    EXPECT_NEAR(run.got.rise_s, run.linear.rise_s, 0.10 * run.linear.rise_s + kPeriodS) << "axis " << c.axis;
    EXPECT_NEAR(run.got.settle_s, run.linear.settle_s, 0.10 * run.linear.settle_s + kPeriodS) << "axis " << c.axis;
    EXPECT_LT(run.got.overshoot, 0.01) << "axis " << c.axis;
  }
}

// With the URDF's friction the servo is slower (Coulomb friction takes a share of a small
// step's effort) but still arrives: rise and 5 % settling under the stated bounds, no faster
// than the frictionless joint, overshoot under 2 %.
TEST(SimHalPsm, ServoTracksAStepWithLimitedBandwidth) {
  for (const StepCase& c : kStepCases) {
    const StepRun run = run_step(c, 1.0);
    EXPECT_LE(run.got.rise_s, c.max_rise_s) << "axis " << c.axis;
    EXPECT_LE(run.got.settle_s, c.max_settle_s) << "axis " << c.axis;
    EXPECT_GE(run.got.rise_s, 0.9 * run.linear.rise_s) << "axis " << c.axis << ": faster than its PD allows";
    EXPECT_LT(run.got.overshoot, 0.02) << "axis " << c.axis;
  }
}

// A large step saturates the servo at the URDF effort limit: the measured effort sits at the
// limit while the joint accelerates, and the arm still arrives.
TEST(SimHalPsm, LargeStepSaturatesAtTheEffortLimit) {
  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  hal_input_frame in = hal.read();
  hal_output_frame out = disabled_output();
  hal_arm_output& cmd = out.arm[HAL_ARM_PSM1];
  cmd.mode = HAL_MODE_POSITION;
  cmd.amplifier_enable = 1;
  for (int i = 0; i < 7; ++i) cmd.position[i] = in.arm[HAL_ARM_PSM1].position[i];
  cmd.position[0] += 0.3;
  const double limit = hal.sim().arm(HAL_ARM_PSM1).model().effort_max[0];
  double peak = 0.0;
  for (int tick = 0; tick < 1500; ++tick) {
    hal.write(out);
    hal.next_tick();
    in = hal.read();
    peak = std::max(peak, std::fabs(in.arm[HAL_ARM_PSM1].effort[0]));
  }
  EXPECT_NEAR(peak, limit, 1e-9);
  EXPECT_NEAR(in.arm[HAL_ARM_PSM1].position[0], cmd.position[0], 1e-3);
}

TEST(SimHalPsm, VelocityModeIntegratesAPositionReference) {
  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  hal_input_frame in = hal.read();
  const double q0 = in.arm[HAL_ARM_PSM1].position[0];
  hal_output_frame out = disabled_output();
  hal_arm_output& cmd = out.arm[HAL_ARM_PSM1];
  cmd.mode = HAL_MODE_VELOCITY;
  cmd.amplifier_enable = 1;
  cmd.velocity[0] = 0.2;  // rad/s for 0.5 s: 0.1 rad
  for (int tick = 0; tick < 500; ++tick) {
    hal.write(out);
    hal.next_tick();
    in = hal.read();
  }
  cmd.velocity[0] = 0.0;
  for (int tick = 0; tick < 500; ++tick) {
    hal.write(out);
    hal.next_tick();
    in = hal.read();
  }
  EXPECT_NEAR(in.arm[HAL_ARM_PSM1].position[0] - q0, 0.1, 2e-3);
}

// HOLD keeps the position HOLD began at, against a tip disturbance; DISABLED engages the brakes
// of the first three axes (held where they were) while the tool axes go limp.
TEST(SimHalPsm, HoldServoesAndDisabledBrakes) {
  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  JointVector q = hal.sim().arm(HAL_ARM_PSM1).position();
  q[1] = 0.3;  // pitched: gravity pulls on the outer axes
  hal.sim().set_arm_state(HAL_ARM_PSM1, q, JointVector::Zero(7));
  hal_output_frame out = disabled_output();
  out.arm[HAL_ARM_PSM1].mode = HAL_MODE_HOLD;
  out.arm[HAL_ARM_PSM1].amplifier_enable = 1;
  for (int tick = 0; tick < 1000; ++tick) {
    hal.read();
    hal.write(out);
    hal.next_tick();
  }
  double hold_error = (hal.sim().arm(HAL_ARM_PSM1).position() - q).head<3>().cwiseAbs().maxCoeff();
  EXPECT_LT(hold_error, 1e-3);

  const JointVector q_brake = hal.sim().arm(HAL_ARM_PSM1).position();
  hal.sim().set_tip_disturbance(HAL_ARM_PSM1, Wrench{Vec3(0.5, 0.0, 0.0), Vec3::Zero()});
  out.arm[HAL_ARM_PSM1].mode = HAL_MODE_DISABLED;
  for (int tick = 0; tick < 1000; ++tick) {
    hal.read();
    hal.write(out);
    hal.next_tick();
  }
  const JointVector q_end = hal.sim().arm(HAL_ARM_PSM1).position();
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(q_end[i], q_brake[i], 1e-3) << "braked axis " << i;
  EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_DISABLED);
  EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).actuator_effort().cwiseAbs().maxCoeff(), 0.0);
}

// --------------------------------------------------------------------------------------------
// The scripted console: a pedal pressed at a simulated time shows from the tick at that time.
TEST(SimHalOperator, ScheduledPedalsShowExactlyAtTheirTick) {
  SimHal hal(make_config({HAL_ARM_MTMR}));
  ASSERT_TRUE(hal.ok());
  ScriptedOperator& op = hal.sim().scripted_operator();
  op.set_present(true);
  op.press(Pedal::kClutch, 5 * kPeriodNs);
  op.release(Pedal::kClutch, 8 * kPeriodNs);
  op.press(Pedal::kCameraPlus, 8 * kPeriodNs);
  op.press(Pedal::kCoag, 8 * kPeriodNs);
  op.release(Pedal::kCoag, 8 * kPeriodNs);  // same time: applied in the order given
  for (int tick = 0; tick < 12; ++tick) {
    const hal_input_frame in = hal.read();
    EXPECT_EQ(in.console.operator_present, 1);
    EXPECT_EQ(in.console.clutch, tick >= 5 && tick < 8 ? 1 : 0) << tick;
    EXPECT_EQ(in.console.camera_plus, tick >= 8 ? 1 : 0) << tick;
    EXPECT_EQ(in.console.coag, 0) << tick;
    hal.next_tick();
  }
  EXPECT_EQ(op.pending(), 0);
  EXPECT_STREQ(pedal_name(Pedal::kCameraMinus), "camera-");
}

// realtime = true paces the simulated clock to the wall clock: 30 simulated periods take at least
// 30 ms of wall time (measured from open()).
TEST(SimHal, RealtimePacesToTheWallClock) {
  SimBackendConfig config = make_config({HAL_ARM_PSM1});
  config.realtime = true;
  timespec start;
  clock_gettime(CLOCK_MONOTONIC, &start);
  SimHal hal(config);
  ASSERT_TRUE(hal.ok());
  for (int tick = 0; tick < 30; ++tick) {
    hal.read();
    hal.write(disabled_output());
    hal.next_tick();
  }
  timespec end;
  clock_gettime(CLOCK_MONOTONIC, &end);
  const double elapsed = (end.tv_sec - start.tv_sec) + 1e-9 * (end.tv_nsec - start.tv_nsec);
  EXPECT_GE(elapsed, 0.030);
  EXPECT_EQ(hal.now(), 30 * kPeriodNs);
}

// --------------------------------------------------------------------------------------------
// Each fault, injected at the time of tick K, shows in tick K's frame and in no frame before.
// The MTM falls (amplifiers off) so that its positions change every tick; PSM1 holds.
class SimHalFaults : public ::testing::TestWithParam<FaultKind> {};

TEST_P(SimHalFaults, VisibleExactlyFromTheInjectionTick) {
  constexpr int kTick = 40;
  const FaultKind kind = GetParam();
  SimHal hal(make_config({HAL_ARM_MTMR, HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  hal.sim().set_arm_state(HAL_ARM_MTMR, mtm_test_pose(), JointVector::Zero(8));

  FaultSpec spec;
  spec.kind = kind;
  spec.start_ns = kTick * kPeriodNs;
  spec.arm = HAL_ARM_MTMR;
  spec.axis = 1;
  switch (kind) {
    case FaultKind::kEncoderJump: spec.jump = 0.05; break;
    case FaultKind::kForceSensorInvalid:
    case FaultKind::kAmplifierFault: spec.arm = HAL_ARM_PSM1; break;
    case FaultKind::kLateRead:
      spec.delay_ns = 3 * kPeriodNs / 2;
      spec.duration_ns = 1;  // that one read
      break;
    case FaultKind::kSensorDropout:
    case FaultKind::kNanReading: spec.axis = -1; break;
    default: break;
  }
  std::string error;
  ASSERT_GE(hal.sim().fault_injector().inject(spec, &error), 0) << error;

  hal_output_frame out = disabled_output();
  out.arm[HAL_ARM_PSM1].mode = HAL_MODE_HOLD;
  out.arm[HAL_ARM_PSM1].amplifier_enable = 1;
  hal_input_frame previous{};
  for (int tick = 0; tick <= kTick + 5; ++tick) {
    const int64_t deadline = (tick + 1) * kPeriodNs;
    const hal_input_frame in = hal.read();
    const bool expect = tick >= kTick;
    const hal_arm_input& mtm = in.arm[HAL_ARM_MTMR];
    const JointVector truth = hal.sim().arm(HAL_ARM_MTMR).position();
    switch (kind) {
      case FaultKind::kSensorDropout:
        for (int i = 0; i < 8; ++i) {
          EXPECT_EQ((mtm.axis_status[i] & HAL_AXIS_STALE) != 0, expect) << tick;
          if (expect) {
            EXPECT_EQ(mtm.position[i], previous.arm[HAL_ARM_MTMR].position[i]) << tick;
          }
        }
        if (tick == kTick) {
          EXPECT_NE(truth[1], mtm.position[1]);
        }
        break;
      case FaultKind::kFrozenEncoder:
        EXPECT_EQ((mtm.axis_status[1] & HAL_AXIS_ENCODER_FAULT) != 0, expect) << tick;
        if (expect) {
          EXPECT_EQ(mtm.position[1], previous.arm[HAL_ARM_MTMR].position[1]) << tick;
        } else if (tick > 0) {
          EXPECT_NE(mtm.position[1], previous.arm[HAL_ARM_MTMR].position[1]) << tick;
        }
        EXPECT_EQ(mtm.position[2], truth[2]);  // the other axes keep updating
        break;
      case FaultKind::kEncoderJump:
        EXPECT_DOUBLE_EQ(mtm.position[1] - truth[1], expect ? 0.05 : 0.0) << tick;
        break;
      case FaultKind::kNanReading:
        for (int i = 0; i < 8; ++i) EXPECT_EQ(std::isnan(mtm.position[i]), expect) << tick;
        EXPECT_EQ(std::isnan(mtm.velocity[0]), expect) << tick;
        break;
      case FaultKind::kForceSensorInvalid:
        EXPECT_EQ(in.trocar[0].valid, expect ? 0 : 1) << tick;
        break;
      case FaultKind::kStaleFrame:
        if (expect) {
          EXPECT_EQ(in.sequence, previous.sequence) << tick;
          EXPECT_EQ(std::memcmp(&in.arm, &previous.arm, sizeof in.arm), 0) << tick;
          EXPECT_EQ(in.timestamp_ns, previous.timestamp_ns);
        } else {
          EXPECT_EQ(in.sequence, static_cast<uint64_t>(tick + 1)) << tick;
        }
        break;
      case FaultKind::kAmplifierFault:
        for (int i = 0; i < 7; ++i) {
          EXPECT_EQ((in.arm[HAL_ARM_PSM1].axis_status[i] & HAL_AXIS_AMPLIFIER_FAULT) != 0, expect && i == 1) << tick;
        }
        if (tick > kTick) {
          EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_DISABLED);
        }
        if (tick < kTick) {
          EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), tick > 0 ? HAL_MODE_HOLD : HAL_MODE_DISABLED);
        }
        break;
      case FaultKind::kLateRead:
        EXPECT_EQ(in.timestamp_ns, tick * kPeriodNs + (tick == kTick ? spec.delay_ns : 0)) << tick;
        EXPECT_EQ(hal.now() > deadline, tick == kTick) << tick << ": the late read overruns its period";
        break;
      case FaultKind::kCount:
        break;
    }
    const hal_fault_report report = hal.faults();
    const uint32_t bits = report.active;
    if (kind != FaultKind::kLateRead) {
      EXPECT_EQ(bits != 0, expect) << tick << ": " << report.last_message;
    }
    previous = in;
    hal.write(out);
    // As the loop does after an overrun: the next deadline on the grid still ahead.
    hal.sleep_until(std::max(deadline, (hal.now() / kPeriodNs + 1) * kPeriodNs));
    if (kind == FaultKind::kLateRead && tick == kTick) break;  // the grid moved on by one tick
  }
  const hal_fault_report report = hal.faults();
  EXPECT_NE(std::string(report.last_message).find(fault_kind_name(kind)), std::string::npos) << report.last_message;
}

INSTANTIATE_TEST_SUITE_P(AllKinds, SimHalFaults,
                         ::testing::Values(FaultKind::kSensorDropout, FaultKind::kFrozenEncoder,
                                           FaultKind::kEncoderJump, FaultKind::kNanReading,
                                           FaultKind::kForceSensorInvalid, FaultKind::kStaleFrame,
                                           FaultKind::kAmplifierFault, FaultKind::kLateRead),
                         [](const ::testing::TestParamInfo<FaultKind>& param_info) {
                           std::string name = fault_kind_name(param_info.param);
                           for (char& ch : name) if (ch == '_') ch = 'X';
                           return name;
                         });

TEST(SimHalFaultInjector, NamesRoundTripAndBadSpecsAreRefused) {
  for (int k = 0; k < static_cast<int>(FaultKind::kCount); ++k) {
    FaultKind kind;
    ASSERT_TRUE(fault_kind_from_name(fault_kind_name(static_cast<FaultKind>(k)), &kind));
    EXPECT_EQ(static_cast<int>(kind), k);
  }
  FaultKind kind;
  EXPECT_FALSE(fault_kind_from_name("gremlins", &kind));

  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  FaultInjector& faults = hal.sim().fault_injector();
  std::string error;
  EXPECT_LT(faults.inject("gremlins", HAL_ARM_PSM1, 0, 0, 0, &error), 0);
  EXPECT_LT(faults.inject("frozen_encoder", HAL_ARM_MTMR, 0, 0, 0, &error), 0);  // absent arm
  EXPECT_LT(faults.inject("frozen_encoder", HAL_ARM_PSM1, 7, 0, 0, &error), 0);  // no axis 7
  EXPECT_LT(faults.inject("frozen_encoder", HAL_ARM_PSM1, -1, 0, 0, &error), 0);  // needs an axis
  EXPECT_LT(faults.inject("late_read", -1, -1, 0, 0, &error), 0);  // needs a delay
  const int id = faults.inject("nan_reading", HAL_ARM_PSM1, 3, 5 * kPeriodNs, 2 * kPeriodNs, &error);
  ASSERT_GE(id, 0) << error;
  EXPECT_FALSE(faults.active(id, 5 * kPeriodNs - 1));
  EXPECT_TRUE(faults.active(id, 5 * kPeriodNs));
  EXPECT_TRUE(faults.active(id, 7 * kPeriodNs - 1));
  EXPECT_FALSE(faults.active(id, 7 * kPeriodNs));  // the duration is over
  faults.clear(id);
  EXPECT_EQ(faults.count(), 0);
}

// An unreported encoder fault changes the data only: no status bit, no fault report.
TEST(SimHalFaultInjector, UnreportedFaultsShowOnlyInTheData) {
  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  FaultSpec spec;
  spec.kind = FaultKind::kEncoderJump;
  spec.arm = HAL_ARM_PSM1;
  spec.axis = 2;
  spec.jump = 0.004;
  spec.reported = false;
  std::string error;
  ASSERT_GE(hal.sim().fault_injector().inject(spec, &error), 0) << error;
  const hal_input_frame in = hal.read();
  EXPECT_DOUBLE_EQ(in.arm[HAL_ARM_PSM1].position[2], 0.104);
  EXPECT_EQ(in.arm[HAL_ARM_PSM1].axis_status[2], 0u);
  EXPECT_EQ(hal.faults().active, 0u);
}

// --------------------------------------------------------------------------------------------
TEST(SimHal, WatchdogDisablesTheArmsWhenWritesStop) {
  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  hal_output_frame out = disabled_output();
  out.arm[HAL_ARM_PSM1].mode = HAL_MODE_HOLD;
  out.arm[HAL_ARM_PSM1].amplifier_enable = 1;
  for (int tick = 0; tick < 10; ++tick) {
    hal.read();
    hal.write(out);
    hal.next_tick();
  }
  EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_HOLD);
  EXPECT_EQ(hal.faults().active & HAL_FAULT_WATCHDOG, 0u);
  hal.sleep_until(hal.now() + 31 * kPeriodNs);  // the controller stalls past 30 ms
  EXPECT_EQ(hal.faults().active & HAL_FAULT_WATCHDOG, static_cast<uint32_t>(HAL_FAULT_WATCHDOG));
  EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_DISABLED);
  hal.write(out);
  hal.next_tick();
  EXPECT_EQ(hal.faults().active & HAL_FAULT_WATCHDOG, 0u);
  EXPECT_NE(hal.faults().latched & HAL_FAULT_WATCHDOG, 0u);
  EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_HOLD);
}

TEST(SimHal, NonFiniteCommandsAreCountedAndNotApplied) {
  SimHal hal(make_config({HAL_ARM_PSM1}));
  ASSERT_TRUE(hal.ok());
  hal_input_frame in = hal.read();
  hal_output_frame out = disabled_output();
  out.arm[HAL_ARM_PSM1].mode = HAL_MODE_POSITION;
  out.arm[HAL_ARM_PSM1].amplifier_enable = 1;
  for (int i = 0; i < 7; ++i) out.arm[HAL_ARM_PSM1].position[i] = in.arm[HAL_ARM_PSM1].position[i];
  out.arm[HAL_ARM_PSM1].position[0] = std::numeric_limits<double>::quiet_NaN();
  hal.write(out);
  hal.next_tick();
  const hal_fault_report report = hal.faults();
  EXPECT_EQ(report.protocol_errors, 1u);
  EXPECT_NE(report.active & HAL_FAULT_PROTOCOL, 0u);
  EXPECT_EQ(hal.sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_DISABLED);  // the last good command
  EXPECT_TRUE(std::isfinite(hal.sim().arm(HAL_ARM_PSM1).position()[0]));
}

// --------------------------------------------------------------------------------------------
// A run is a function of its configuration, seed and script: two runs give identical frames
// (field by field, bit for bit), here with measurement noise, the world (tissue, needle,
// trocar noise), a hand and a fault; another seed gives other frames.
struct ScriptedRun {
  std::vector<hal_input_frame> frames;
};

ScriptedRun run_scripted(uint32_t seed) {
  SimBackendConfig config = make_config({HAL_ARM_MTMR, HAL_ARM_MTML, HAL_ARM_PSM1, HAL_ARM_PSM2});
  config.seed = seed;
  config.with_world = true;
  for (SimArmSetup& arm : config.arms) {
    arm.params.position_noise = 1e-5;
    arm.params.velocity_noise = 1e-3;
    arm.params.effort_noise = 1e-3;
  }
  SimHal hal(config);
  ScriptedRun run;
  if (!hal.ok()) return run;
  RobotModel mtm = load_model(HAL_ARM_MTMR);
  suture::ModelWorkspace ws;
  ScriptedOperator& op = hal.sim().scripted_operator();
  op.apply_hand_wrench(Hand::kRight, Vec3(1.0, 0.0, 0.5), Vec3::Zero(), 100 * kPeriodNs);
  op.press(Pedal::kCoag, 200 * kPeriodNs);
  op.set_gripper(Hand::kRight, 0.5, 300 * kPeriodNs);
  std::string error;
  hal.sim().fault_injector().inject("frozen_encoder", HAL_ARM_PSM2, 3, 400 * kPeriodNs, 50 * kPeriodNs, &error);
  for (int tick = 0; tick < 600; ++tick) {
    const hal_input_frame in = hal.read();
    run.frames.push_back(in);
    hal_output_frame out = disabled_output();
    out.sequence = in.sequence;
    gravity_compensation(mtm, ws, in.arm[HAL_ARM_MTMR], out.arm[HAL_ARM_MTMR]);
    hal_arm_output& psm = out.arm[HAL_ARM_PSM1];
    psm.mode = HAL_MODE_POSITION;
    psm.amplifier_enable = 1;
    for (int i = 0; i < 7; ++i) psm.position[i] = hal.sim().config().arms[HAL_ARM_PSM1].params.initial_position[i];
    psm.position[2] += 0.03 * std::sin(tick * 1e-2);
    hal.write(out);
    hal.next_tick();
  }
  return run;
}

bool same_frame(const hal_input_frame& a, const hal_input_frame& b) {
  if (a.sequence != b.sequence || a.timestamp_ns != b.timestamp_ns) return false;
  for (int arm = 0; arm < HAL_ARM_COUNT; ++arm) {
    const hal_arm_input& x = a.arm[arm];
    const hal_arm_input& y = b.arm[arm];
    if (x.present != y.present || x.axis_count != y.axis_count) return false;
    if (std::memcmp(x.position, y.position, sizeof x.position) || std::memcmp(x.velocity, y.velocity, sizeof x.velocity) ||
        std::memcmp(x.effort, y.effort, sizeof x.effort) || std::memcmp(x.axis_status, y.axis_status, sizeof x.axis_status)) {
      return false;
    }
  }
  if (std::memcmp(&a.console, &b.console, sizeof a.console)) return false;
  for (int i = 0; i < 2; ++i) {
    if (std::memcmp(a.trocar[i].force, b.trocar[i].force, sizeof a.trocar[i].force) || a.trocar[i].valid != b.trocar[i].valid) {
      return false;
    }
  }
  return true;
}

TEST(SimHal, SameSeedGivesIdenticalFrames) {
  const ScriptedRun a = run_scripted(7);
  const ScriptedRun b = run_scripted(7);
  const ScriptedRun c = run_scripted(8);
  ASSERT_EQ(a.frames.size(), 600u);
  ASSERT_EQ(b.frames.size(), a.frames.size());
  ASSERT_EQ(c.frames.size(), a.frames.size());
  int differing_from_other_seed = 0;
  for (size_t k = 0; k < a.frames.size(); ++k) {
    ASSERT_TRUE(same_frame(a.frames[k], b.frames[k])) << "frame " << k;
    if (!same_frame(a.frames[k], c.frames[k])) ++differing_from_other_seed;
  }
  EXPECT_GT(differing_from_other_seed, 500);
}

// --------------------------------------------------------------------------------------------
// The PSMs act on the world: PSM1 mounted above the tissue pushes its tool tip 5 mm into it; the
// contact force comes back through J^T and shows in the insertion axis's servo effort.
TEST(SimHalWorld, ToolTipContactPushesBackOnThePsm) {
  SimBackendConfig config = make_config({HAL_ARM_PSM1});
  config.arms[HAL_ARM_PSM1].base_position_m[0] = 0.0;  // RCM straight above the tissue centre
  config.with_world = true;
  config.world_params.grasp.initial_holder = -1;  // the needle lies on the tissue, away from here
  SimHal hal(config);
  ASSERT_TRUE(hal.ok());
  World* world = hal.sim().world();
  ASSERT_NE(world, nullptr);
  const Pose tip = hal.sim().arm(HAL_ARM_PSM1).tip_pose_world();
  EXPECT_NEAR(tip.p.x(), 0.0, 1e-9);
  const double surface = world->tissue().surface_z_m;
  const double to_surface = tip.p.z() - surface;  // the instrument points down (-z)
  ASSERT_GT(to_surface, 0.0);

  hal_input_frame in = hal.read();
  hal_output_frame out = disabled_output();
  hal_arm_output& cmd = out.arm[HAL_ARM_PSM1];
  cmd.mode = HAL_MODE_POSITION;
  cmd.amplifier_enable = 1;
  for (int i = 0; i < 7; ++i) cmd.position[i] = in.arm[HAL_ARM_PSM1].position[i];
  for (int tick = 0; tick < 200; ++tick) {  // in the air: the servo carries the weight only
    hal.write(out);
    hal.next_tick();
    in = hal.read();
  }
  const double free_effort = in.arm[HAL_ARM_PSM1].effort[2];
  cmd.position[2] += to_surface + 0.005;
  for (int tick = 0; tick < 1000; ++tick) {
    hal.write(out);
    hal.next_tick();
    in = hal.read();
  }
  const ToolContact& contact = world->tissue().contact[0];
  EXPECT_TRUE(contact.touching);
  const double push = contact.force_on_tool_world.z();
  EXPECT_GT(push, 0.5);  // the tissue pushes the tool up
  // The insertion servo now also pushes against the tissue: its effort grows by about the
  // contact force along the shaft (z down, so +push on the tool is -push along the axis).
  const double extra = in.arm[HAL_ARM_PSM1].effort[2] - free_effort;
  std::printf("[ measured ] contact %.2f N, insertion effort change %.2f N\n", push, extra);
  EXPECT_NEAR(extra, push, 0.1 * push + 0.05);
  EXPECT_LT(hal.sim().arm(HAL_ARM_PSM1).tip_pose_world().p.z(), surface);
}

// --------------------------------------------------------------------------------------------
// read, write, sleep_until, now_ns and faults allocate nothing: 5000 periods of all four arms
// with the world, noise, the operator's hand and an active fault.
TEST(SimHal, TickAllocatesNothing) {
  if (!suture::test_support::allocation_counting_active()) GTEST_SKIP() << "allocation counting off (sanitizer build)";
  SimBackendConfig config = make_config({HAL_ARM_MTMR, HAL_ARM_MTML, HAL_ARM_PSM1, HAL_ARM_PSM2});
  config.with_world = true;
  config.arms[HAL_ARM_PSM1].params.effort_noise = 1e-3;
  SimHal hal(config);
  ASSERT_TRUE(hal.ok());
  RobotModel mtmr = load_model(HAL_ARM_MTMR);
  RobotModel mtml = load_model(HAL_ARM_MTML);
  suture::ModelWorkspace ws;
  ScriptedOperator& op = hal.sim().scripted_operator();
  op.grab_handle(Hand::kLeft);
  Pose goal = hal.sim().arm(HAL_ARM_MTML).tip_pose_world();
  goal.p.x() += 0.01;
  op.move_hand_to(Hand::kLeft, goal, 1.0, 100 * kPeriodNs);
  op.press(Pedal::kClutch, 2000 * kPeriodNs);
  std::string error;
  ASSERT_GE(hal.sim().fault_injector().inject("sensor_dropout", HAL_ARM_PSM2, -1, 3000 * kPeriodNs, 10 * kPeriodNs, &error), 0);
  FaultSpec late;
  late.kind = FaultKind::kLateRead;
  late.start_ns = 4000 * kPeriodNs;
  late.duration_ns = 1;
  late.delay_ns = 2 * kPeriodNs;
  ASSERT_GE(hal.sim().fault_injector().inject(late, &error), 0) << error;

  hal_input_frame in;
  hal_output_frame out = disabled_output();
  hal_fault_report report;
  suture::test_support::AllocationScope scope;
  for (int tick = 0; tick < 5000; ++tick) {
    sim_hal_methods.read(as_hal_backend(&hal.sim()), &in);
    gravity_compensation(mtmr, ws, in.arm[HAL_ARM_MTMR], out.arm[HAL_ARM_MTMR]);
    gravity_compensation(mtml, ws, in.arm[HAL_ARM_MTML], out.arm[HAL_ARM_MTML]);
    for (int a : {HAL_ARM_PSM1, HAL_ARM_PSM2}) {
      out.arm[a].mode = HAL_MODE_HOLD;
      out.arm[a].amplifier_enable = 1;
    }
    sim_hal_methods.write(as_hal_backend(&hal.sim()), &out);
    sim_hal_methods.faults(as_hal_backend(&hal.sim()), &report);
    const int64_t now = sim_hal_methods.now_ns(as_hal_backend(&hal.sim()));
    sim_hal_methods.sleep_until(as_hal_backend(&hal.sim()), (now / kPeriodNs + 1) * kPeriodNs);
  }
  EXPECT_EQ(scope.allocations(), 0u);
}

}  // namespace
