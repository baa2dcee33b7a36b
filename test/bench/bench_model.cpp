// Robot-model benchmark: the project's FK, frame Jacobian, RNEA, CRBA and forward dynamics on the
// PSM and MTMR URDFs, timed side by side with Pinocchio in the same run.
//
//   bench_model [--out-dir DIR] [--batches N]
//
// For each robot it loads config/urdf/<robot>.urdf with the project's loader and, when the build
// found Pinocchio (test/bench/pinocchio.mk defines SUTURE_HAVE_PINOCCHIO), builds the same robot
// in Pinocchio: with Pinocchio's own URDF parser (libpinocchio_parsers.so from the pin wheel,
// loaded with dlopen, see parse_with_pinocchio) or, when that library cannot be used,
// programmatically from the project's RobotModel. Both sides must give the same pose, Jacobian,
// tau, M and qdd (relative error <= 1e-9) on every configuration before anything is timed.
//
// Timing: a fixed set of random configurations; one batch calls the function once per
// configuration, repeated so that a batch lasts about 2 ms; the project's and Pinocchio's batches
// alternate (and swap order every batch) so machine noise hits both alike; the figure is the
// median ns per call over the batches. The project's timed calls must not allocate (counted by
// test/support/alloc_counter). Writes DIR/model.json. Exit status 1 on any mismatch or
// allocation.
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/model.h"
#include "core/model/urdf_loader.h"
#include "test/support/alloc_counter.h"

#include <sys/utsname.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/StdVector>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#ifdef SUTURE_HAVE_PINOCCHIO
// Pinocchio's own debug checks (for instance assert(model.check(data)) at the top of every
// algorithm, a walk over the whole model) are compiled out, as in any release build of Pinocchio.
// Eigen was included above with the project's settings, so Eigen's own assertions stay exactly as
// they are in the project's library: the two sides run the same Eigen.
#ifndef NDEBUG
#define SUTURE_BENCH_UNDEF_NDEBUG
#define NDEBUG
#endif
#include <cassert>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#ifndef SUTURE_PINOCCHIO_NO_DLOPEN
#include <dlfcn.h>

#include <pinocchio/parsers/urdf.hpp>
#endif

#ifdef SUTURE_BENCH_UNDEF_NDEBUG
#undef NDEBUG
#undef SUTURE_BENCH_UNDEF_NDEBUG
#endif
#include <cassert>
#endif

namespace {

using namespace suture;

constexpr int kConfigs = 64;             // random configurations per robot
constexpr double kBatchTargetNs = 2e6;   // a batch lasts about this long
constexpr double kTolerance = 1e-9;      // relative agreement required between the two sides

volatile double g_sink = 0.0;  // keeps every result alive

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// One batch: reps passes over the configurations; returns ns per call.
template <class F>
double run_batch(F& call, int reps) {
  double acc = 0.0;
  const int64_t t0 = now_ns();
  for (int r = 0; r < reps; ++r) {
    for (int k = 0; k < kConfigs; ++k) acc += call(k);
  }
  const int64_t t1 = now_ns();
  g_sink = g_sink + acc;
  return static_cast<double>(t1 - t0) / (static_cast<double>(reps) * kConfigs);
}

using BatchFn = std::function<double(int reps)>;

template <class F>
BatchFn make_batch(F call) {
  return [call](int reps) mutable { return run_batch(call, reps); };
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// max |a - b| / max |b|: one relative figure for a whole pose, Jacobian, vector or matrix.
template <class A, class B>
double rel_err(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  const double scale = b.cwiseAbs().maxCoeff();
  const double diff = (a - b).cwiseAbs().maxCoeff();
  return scale > 0.0 ? diff / scale : diff;
}

Eigen::Matrix<double, 3, 4> pose34(const Mat3& R, const Vec3& p) {
  Eigen::Matrix<double, 3, 4> out;
  out << R, p;
  return out;
}

struct RobotSpec {
  const char* key;   // prefix of the figures' names
  const char* urdf;  // relative to the source tree
  const char* tip;   // frame for FK and the Jacobian
};

const RobotSpec kRobots[] = {
    {"psm", "config/urdf/psm_lnd.urdf", "tool_tip"},
    {"mtmr", "config/urdf/mtmr.urdf", "handle"},
};

const char* const kOps[] = {"fk", "jacobian", "rnea", "crba", "fd"};
constexpr int kOpCount = 5;

// The project's side of one robot: model, workspace, inputs and outputs, all allocated once.
struct ProjectSide {
  RobotModel model;
  ModelWorkspace ws;
  int tip = -1;
  JointVector q[kConfigs], qd[kConfigs], qdd[kConfigs], tau[kConfigs];
  JointVector out_vec;
  JointMatrix out_mat;
  Jacobian out_jac;
};

struct Op {
  std::string name;
  BatchFn project;
  BatchFn reference;  // empty without Pinocchio
  int reps = 1;
  std::vector<double> project_ns, reference_ns;
};

#ifdef SUTURE_HAVE_PINOCCHIO
namespace pin = pinocchio;

// Pinocchio's side of one robot.
struct PinSide {
  pin::Model model;
  std::unique_ptr<pin::Data> data;
  pin::FrameIndex tip = 0;
  std::string source;          // how the model was built
  std::vector<int> q_index;    // per project joint: index in Pinocchio's q
  std::vector<int> q_size;     // 1, or 2 for an unbounded revolute joint (cos, sin)
  std::vector<int> v_index;    // per project joint: index in Pinocchio's v
  std::vector<Eigen::VectorXd> q, v, a, tau;
  pin::Data::Matrix6x jac;
};

#ifndef SUTURE_PINOCCHIO_NO_DLOPEN
// Pinocchio's URDF parser, from the wheel's prebuilt libpinocchio_parsers.so.
//
// It is loaded with dlopen(RTLD_DEEPBIND) rather than linked: the library needs the wheel's
// urdfdom (liburdfdom_model.so.6, built on newer urdfdom headers), while the project's loader uses
// Debian's urdfdom 3.0 (urdfdom_headers 1.0.5). Both export urdf::parseURDFFile; linked normally,
// the dynamic linker binds Pinocchio's call to whichever library comes first (Debian's, in this
// binary), handing Pinocchio objects laid out for other headers. RTLD_DEEPBIND makes the parser
// resolve against its own dependencies first.
//
// The entry point is pinocchio::urdf::details::parseRootTree(filename, visitor, root_joint,
// root_joint_name, mimic), exported by the library; buildModel() in the header is a thin template
// over it. The mangled name below is Pinocchio 3.x/4.x's; if it changes, dlsym fails and the
// benchmark falls back to the programmatic model, saying so.
using ParseRootTreeFn = void (*)(const std::string&, pin::urdf::details::UrdfVisitor&,
                                 boost::optional<const pin::parsers::JointModel&>,
                                 boost::optional<const std::string&>, bool);
constexpr const char* kParseRootTreeSymbol =
    "_ZN9pinocchio4urdf7details13parseRootTreeERKNSt7__cxx1112basic_stringIcSt11char_traitsIcESaIcEE"
    "ERNS1_11UrdfVisitorEN5boost8optionalIRKNS_13JointModelTplIdLi0ENS_25JointCollectionDefaultTplE"
    "EEEENSD_IS9_EEb";

bool parse_with_pinocchio(const std::string& urdf, pin::Model& out, std::string& why) {
  static void* handle = nullptr;
  static ParseRootTreeFn parse = nullptr;
  static std::string load_error;
  if (!handle && load_error.empty()) {
    const char* lib = SUTURE_PINOCCHIO_LIBDIR "/libpinocchio_parsers.so";
    handle = dlopen(lib, RTLD_NOW | RTLD_LOCAL | RTLD_DEEPBIND);
    if (!handle) {
      load_error = std::string("dlopen failed: ") + dlerror();
    } else {
      parse = reinterpret_cast<ParseRootTreeFn>(dlsym(handle, kParseRootTreeSymbol));
      if (!parse) load_error = std::string("parseRootTree not found in ") + lib;
    }
  }
  if (!parse) {
    why = load_error;
    return false;
  }
  try {
    pin::Model parsed;
    pin::urdf::details::UrdfVisitor visitor(parsed);
    parse(urdf, visitor, boost::none, boost::none, false);
    out = parsed;
  } catch (const std::exception& e) {
    why = std::string("Pinocchio's URDF parser threw: ") + e.what();
    return false;
  }
  return true;
}
#endif

pin::JointModel pin_joint(JointType type, const Vec3& axis) {
  const bool revolute = type == JointType::kRevolute;
  if (axis.isApprox(Vec3::UnitX(), 1e-12)) return revolute ? pin::JointModel(pin::JointModelRX()) : pin::JointModel(pin::JointModelPX());
  if (axis.isApprox(Vec3::UnitY(), 1e-12)) return revolute ? pin::JointModel(pin::JointModelRY()) : pin::JointModel(pin::JointModelPY());
  if (axis.isApprox(Vec3::UnitZ(), 1e-12)) return revolute ? pin::JointModel(pin::JointModelRZ()) : pin::JointModel(pin::JointModelPZ());
  if (revolute) return pin::JointModel(pin::JointModelRevoluteUnaligned(axis));
  return pin::JointModel(pin::JointModelPrismaticUnaligned(axis));
}

// The same robot built joint by joint from the project's RobotModel (placements, axes,
// inertias, frames), choosing the joint types Pinocchio's parser would (RX/RY/RZ, PX/PY/PZ for
// axis-aligned joints). Continuous joints become bounded revolute joints here, so q is 1-D.
pin::Model pin_from_project(const RobotModel& m) {
  pin::Model pm;
  pm.name = m.name;
  pin::JointIndex parent = 0;
  for (int i = 0; i < m.dof; ++i) {
    const pin::SE3 placement(m.joint_origin[i].R, m.joint_origin[i].p);
    const pin::JointIndex id = pm.addJoint(parent, pin_joint(m.type[i], m.axis[i]), placement, m.joint_name[i]);
    const BodyInertia& b = m.body[i];
    pm.appendBodyToJoint(id, pin::Inertia(b.mass, b.com, b.inertia_about_com), pin::SE3::Identity());
    parent = id;
  }
  for (int f = 0; f < m.frame_count; ++f) {
    const NamedFrame& nf = m.frame[f];
    const pin::JointIndex joint = nf.body < 0 ? 0 : static_cast<pin::JointIndex>(nf.body + 1);
    pm.addFrame(pin::Frame(nf.name, joint, pin::SE3(nf.offset.R, nf.offset.p), pin::OP_FRAME), false);
  }
  return pm;
}

// Matches Pinocchio's joints to the project's by name and fills the inputs. False with a reason
// when the two models do not describe the same chain.
bool map_pin_side(const ProjectSide& ps, PinSide& pn, std::string& why) {
  const RobotModel& m = ps.model;
  if (pn.model.nv != m.dof) {
    why = "Pinocchio has nv = " + std::to_string(pn.model.nv) + ", the project has dof = " + std::to_string(m.dof);
    return false;
  }
  if (!pn.model.existFrame(m.frame[ps.tip].name)) {
    why = std::string("Pinocchio has no frame '") + m.frame[ps.tip].name + "'";
    return false;
  }
  pn.tip = pn.model.getFrameId(m.frame[ps.tip].name);
  pn.q_index.assign(m.dof, 0);
  pn.q_size.assign(m.dof, 1);
  pn.v_index.assign(m.dof, 0);
  for (int i = 0; i < m.dof; ++i) {
    if (!pn.model.existJointName(m.joint_name[i])) {
      why = std::string("Pinocchio has no joint '") + m.joint_name[i] + "'";
      return false;
    }
    const pin::JointIndex id = pn.model.getJointId(m.joint_name[i]);
    const auto& j = pn.model.joints[id];
    if (j.nv() != 1 || (j.nq() != 1 && j.nq() != 2)) {
      why = std::string("joint '") + m.joint_name[i] + "' is " + j.shortname() + " in Pinocchio";
      return false;
    }
    pn.q_index[i] = j.idx_q();
    pn.q_size[i] = j.nq();
    pn.v_index[i] = j.idx_v();
  }
  pn.data = std::make_unique<pin::Data>(pn.model);
  pn.q.assign(kConfigs, Eigen::VectorXd::Zero(pn.model.nq));
  pn.v.assign(kConfigs, Eigen::VectorXd::Zero(pn.model.nv));
  pn.a.assign(kConfigs, Eigen::VectorXd::Zero(pn.model.nv));
  pn.tau.assign(kConfigs, Eigen::VectorXd::Zero(pn.model.nv));
  for (int k = 0; k < kConfigs; ++k) {
    for (int i = 0; i < m.dof; ++i) {
      if (pn.q_size[i] == 1) {
        pn.q[k][pn.q_index[i]] = ps.q[k][i];
      } else {
        pn.q[k][pn.q_index[i]] = std::cos(ps.q[k][i]);
        pn.q[k][pn.q_index[i] + 1] = std::sin(ps.q[k][i]);
      }
      pn.v[k][pn.v_index[i]] = ps.qd[k][i];
      pn.a[k][pn.v_index[i]] = ps.qdd[k][i];
      pn.tau[k][pn.v_index[i]] = ps.tau[k][i];
    }
  }
  pn.jac = pin::Data::Matrix6x::Zero(6, pn.model.nv);
  return true;
}

struct CheckResult {
  double worst[kOpCount] = {};
  int worst_config[kOpCount] = {};
  bool ok() const {
    for (double e : worst) {
      if (!(e <= kTolerance)) return false;
    }
    return true;
  }
};

// Compares every quantity on every configuration; on a mismatch prints the exact case.
CheckResult check_against(ProjectSide& ps, PinSide& pn, const char* robot) {
  CheckResult r;
  const RobotModel& m = ps.model;
  const int n = m.dof;
  pin::Data& d = *pn.data;
  Eigen::MatrixXd project_out[kOpCount], pin_out[kOpCount];
  Eigen::MatrixXd worst_project[kOpCount], worst_pin[kOpCount];
  for (int k = 0; k < kConfigs; ++k) {
    // FK
    forward_kinematics(m, ps.ws, ps.q[k]);
    const Pose pose = frame_pose(m, ps.ws, ps.tip);
    project_out[0] = pose34(pose.R, pose.p);
    pin::forwardKinematics(pn.model, d, pn.q[k]);
    const pin::SE3& oMf = pin::updateFramePlacement(pn.model, d, pn.tip);
    pin_out[0] = pose34(oMf.rotation(), oMf.translation());
    // Jacobian, world axes at the frame's origin (Pinocchio's LOCAL_WORLD_ALIGNED)
    forward_kinematics(m, ps.ws, ps.q[k]);
    frame_jacobian(m, ps.ws, ps.tip, JacobianFrame::kWorld, ps.out_jac);
    project_out[1] = ps.out_jac;
    pin::Data::Matrix6x J = pin::Data::Matrix6x::Zero(6, pn.model.nv);
    pin::computeFrameJacobian(pn.model, d, pn.q[k], pn.tip, pin::LOCAL_WORLD_ALIGNED, J);
    pin_out[1].resize(6, n);
    for (int i = 0; i < n; ++i) pin_out[1].col(i) = J.col(pn.v_index[i]);
    // RNEA
    inverse_dynamics(m, ps.ws, ps.q[k], ps.qd[k], ps.qdd[k], ps.out_vec);
    project_out[2] = ps.out_vec;
    pin::rnea(pn.model, d, pn.q[k], pn.v[k], pn.a[k]);
    pin_out[2].resize(n, 1);
    for (int i = 0; i < n; ++i) pin_out[2](i) = d.tau[pn.v_index[i]];
    // CRBA (Pinocchio fills the upper triangle only)
    mass_matrix(m, ps.ws, ps.q[k], ps.out_mat);
    project_out[3] = ps.out_mat;
    pin::crba(pn.model, d, pn.q[k]);
    Eigen::MatrixXd M = d.M;
    M.triangularView<Eigen::StrictlyLower>() = M.transpose();
    pin_out[3].resize(n, n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) pin_out[3](i, j) = M(pn.v_index[i], pn.v_index[j]);
    }
    // Forward dynamics
    forward_dynamics(m, ps.ws, ps.q[k], ps.qd[k], ps.tau[k], ps.out_vec);
    project_out[4] = ps.out_vec;
    pin::aba(pn.model, d, pn.q[k], pn.v[k], pn.tau[k]);
    pin_out[4].resize(n, 1);
    for (int i = 0; i < n; ++i) pin_out[4](i) = d.ddq[pn.v_index[i]];

    for (int op = 0; op < kOpCount; ++op) {
      const double e = rel_err(project_out[op], pin_out[op]);
      if (k == 0 || e > r.worst[op] || std::isnan(e)) {
        r.worst[op] = e;
        r.worst_config[op] = k;
        worst_project[op] = project_out[op];
        worst_pin[op] = pin_out[op];
      }
    }
  }
  for (int op = 0; op < kOpCount; ++op) {
    if (r.worst[op] <= kTolerance) continue;
    const int k = r.worst_config[op];
    const Eigen::IOFormat fmt(Eigen::FullPrecision, 0, ", ", "\n", "    [", "]");
    std::printf("MISMATCH %s.%s: relative error %.3e > %.0e at configuration %d\n", robot, kOps[op],
                r.worst[op], kTolerance, k);
    std::printf("  q   = ");
    for (int i = 0; i < n; ++i) std::printf("%.17g ", ps.q[k][i]);
    std::printf("\n  qd  = ");
    for (int i = 0; i < n; ++i) std::printf("%.17g ", ps.qd[k][i]);
    std::printf("\n  qdd = ");
    for (int i = 0; i < n; ++i) std::printf("%.17g ", ps.qdd[k][i]);
    std::printf("\n  tau = ");
    for (int i = 0; i < n; ++i) std::printf("%.17g ", ps.tau[k][i]);
    std::printf("\n  project:\n");
    std::fflush(stdout);
    std::cout << worst_project[op].format(fmt) << "\n  pinocchio:\n" << worst_pin[op].format(fmt) << "\n";
    std::cout.flush();
  }
  return r;
}

void print_check(const char* robot, const PinSide& pn, const CheckResult& r) {
  std::printf("check %-5s vs Pinocchio (%s):", robot, pn.source.c_str());
  for (int op = 0; op < kOpCount; ++op) std::printf(" %s %.1e", kOps[op], r.worst[op]);
  std::printf("  %s (max relative error over %d configurations, tolerance %.0e)\n", r.ok() ? "PASS" : "FAIL",
              kConfigs, kTolerance);
}
#endif  // SUTURE_HAVE_PINOCCHIO

void fill_configurations(ProjectSide& ps, uint64_t seed) {
  const RobotModel& m = ps.model;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int k = 0; k < kConfigs; ++k) {
    ps.q[k].resize(m.dof);
    ps.qd[k].resize(m.dof);
    ps.qdd[k].resize(m.dof);
    JointVector qdd_target(m.dof);
    for (int i = 0; i < m.dof; ++i) {
      double lo = m.position_min[i], hi = m.position_max[i];
      if (!std::isfinite(lo) || !std::isfinite(hi)) {
        lo = -M_PI;
        hi = M_PI;
      }
      ps.q[k][i] = lo + (hi - lo) * 0.5 * (unit(rng) + 1.0);
      ps.qd[k][i] = unit(rng);
      ps.qdd[k][i] = 2.0 * unit(rng);
      qdd_target[i] = 2.0 * unit(rng);
    }
    // Torques that produce a moderate acceleration, so forward dynamics is compared on sensible
    // magnitudes (the wrist's inertias are tiny; arbitrary torques give huge qdd).
    inverse_dynamics(m, ps.ws, ps.q[k], ps.qd[k], qdd_target, ps.tau[k]);
  }
  ps.out_vec.setZero(m.dof);
  ps.out_mat.setZero(m.dof, m.dof);
  ps.out_jac.setZero(6, m.dof);
}

void add_project_ops(ProjectSide& ps, const char* robot, std::vector<Op>& ops) {
  const RobotModel& m = ps.model;
  ModelWorkspace& ws = ps.ws;
  const int tip = ps.tip;
  const int last = m.dof - 1;
  const std::string key = robot;
  ProjectSide* p = &ps;
  ops.push_back({key + ".fk", make_batch([p, &m, &ws, tip](int k) {
                   forward_kinematics(m, ws, p->q[k]);
                   const Pose pose = frame_pose(m, ws, tip);
                   return pose.p[0] + pose.R(0, 0);
                 }), {}, 1, {}, {}});
  ops.push_back({key + ".jacobian", make_batch([p, &m, &ws, tip, last](int k) {
                   forward_kinematics(m, ws, p->q[k]);
                   frame_jacobian(m, ws, tip, JacobianFrame::kWorld, p->out_jac);
                   return p->out_jac(0, 0) + p->out_jac(5, last);
                 }), {}, 1, {}, {}});
  ops.push_back({key + ".rnea", make_batch([p, &m, &ws, last](int k) {
                   inverse_dynamics(m, ws, p->q[k], p->qd[k], p->qdd[k], p->out_vec);
                   return p->out_vec[0] + p->out_vec[last];
                 }), {}, 1, {}, {}});
  ops.push_back({key + ".crba", make_batch([p, &m, &ws, last](int k) {
                   mass_matrix(m, ws, p->q[k], p->out_mat);
                   return p->out_mat(0, 0) + p->out_mat(last, last);
                 }), {}, 1, {}, {}});
  ops.push_back({key + ".fd", make_batch([p, &m, &ws, last](int k) {
                   forward_dynamics(m, ws, p->q[k], p->qd[k], p->tau[k], p->out_vec);
                   return p->out_vec[0] + p->out_vec[last];
                 }), {}, 1, {}, {}});
}

#ifdef SUTURE_HAVE_PINOCCHIO
// The same five calls in Pinocchio. Its closest equivalents: FK = forwardKinematics +
// updateFramePlacement; Jacobian = computeFrameJacobian (its own FK over the frame's supporting
// joints + the Jacobian) in LOCAL_WORLD_ALIGNED, which is the project's kWorld; RNEA = rnea;
// CRBA = crba (upper triangle, as Pinocchio leaves it); forward dynamics = aba.
void add_pin_ops(PinSide& pn, std::vector<Op>& ops, size_t first) {
  PinSide* p = &pn;
  const pin::Model* pm = &pn.model;
  pin::Data* d = pn.data.get();
  const pin::FrameIndex tip = pn.tip;
  const int last = pn.model.nv - 1;
  ops[first + 0].reference = make_batch([p, pm, d, tip](int k) {
    pin::forwardKinematics(*pm, *d, p->q[k]);
    const pin::SE3& oMf = pin::updateFramePlacement(*pm, *d, tip);
    return oMf.translation()[0] + oMf.rotation()(0, 0);
  });
  ops[first + 1].reference = make_batch([p, pm, d, tip, last](int k) {
    pin::computeFrameJacobian(*pm, *d, p->q[k], tip, pin::LOCAL_WORLD_ALIGNED, p->jac);
    return p->jac(0, 0) + p->jac(5, last);
  });
  ops[first + 2].reference = make_batch([p, pm, d, last](int k) {
    const Eigen::VectorXd& tau = pin::rnea(*pm, *d, p->q[k], p->v[k], p->a[k]);
    return tau[0] + tau[last];
  });
  ops[first + 3].reference = make_batch([p, pm, d, last](int k) {
    const Eigen::MatrixXd& M = pin::crba(*pm, *d, p->q[k]);
    return M(0, 0) + M(last, last);
  });
  ops[first + 4].reference = make_batch([p, pm, d, last](int k) {
    const Eigen::VectorXd& qdd = pin::aba(*pm, *d, p->q[k], p->v[k], p->tau[k]);
    return qdd[0] + qdd[last];
  });
}
#endif

std::string machine_line() {
  std::string cpu = "unknown CPU";
  std::ifstream info("/proc/cpuinfo");
  std::string line;
  while (std::getline(info, line)) {
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      if (colon != std::string::npos) cpu = line.substr(colon + 2);
      break;
    }
  }
  struct utsname u {};
  uname(&u);
  return cpu + ", " + std::to_string(sysconf(_SC_NPROCESSORS_ONLN)) + " CPUs, Linux " + u.release;
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

bool write_json(const std::string& dir, const std::vector<Op>& ops, const char* reference) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  const std::string path = dir + "/model.json";
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "bench_model: cannot write %s: %s\n", path.c_str(), std::strerror(errno));
    return false;
  }
  std::fprintf(f, "[\n");
  for (size_t i = 0; i < ops.size(); ++i) {
    const Op& op = ops[i];
    const double value = median(op.project_ns);
    const bool has_ref = static_cast<bool>(op.reference) && reference;
    const double ref = has_ref ? median(op.reference_ns) : NAN;
    std::fprintf(f,
                 "  {\"name\": \"%s\", \"unit\": \"ns\", \"value\": %s, \"reference\": %s, "
                 "\"reference_value\": %s, \"ratio\": %s}%s\n",
                 op.name.c_str(), json_number(value).c_str(),
                 has_ref ? (std::string("\"") + reference + "\"").c_str() : "null",
                 json_number(ref).c_str(), json_number(has_ref ? value / ref : NAN).c_str(),
                 i + 1 < ops.size() ? "," : "");
  }
  std::fprintf(f, "]\n");
  std::fclose(f);
  std::printf("wrote %s\n", path.c_str());
  return true;
}

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--out-dir DIR] [--batches N]\n", argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out_dir = "build/bench";
  int batches = 31;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out-dir" && i + 1 < argc) {
      out_dir = argv[++i];
    } else if (a == "--batches" && i + 1 < argc) {
      batches = std::atoi(argv[++i]);
      if (batches < 1) return usage(argv[0]);
    } else {
      return usage(argv[0]);
    }
  }

  std::printf("bench_model: %s\n", machine_line().c_str());
  bool failed = false;
  const char* reference = nullptr;
#ifdef SUTURE_HAVE_PINOCCHIO
  reference = "pinocchio";
  std::printf("reference: Pinocchio %s (header-only algorithms compiled here, Eigen %d.%d.%d)\n", PINOCCHIO_VERSION,
              EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
  std::vector<std::unique_ptr<PinSide>> pin_sides;
#else
  std::printf("reference: Pinocchio NOT AVAILABLE (pip package `pin` not found when this was built; run\n"
              "           tools/install_bench_deps.sh and rebuild); timing the project only\n");
#endif

  std::vector<std::unique_ptr<ProjectSide>> sides;
  std::vector<Op> ops;
  uint64_t seed = 20240611;
  for (const RobotSpec& spec : kRobots) {
    auto ps = std::make_unique<ProjectSide>();
    const std::string urdf = std::string(SUTURE_SOURCE_DIR) + "/" + spec.urdf;
    LoadError error;
    if (!load_urdf(urdf.c_str(), &ps->model, &error)) {
      std::fprintf(stderr, "bench_model: %s\n", error.message);
      return 1;
    }
    ps->tip = find_frame(ps->model, spec.tip);
    if (ps->tip < 0) {
      std::fprintf(stderr, "bench_model: %s has no frame '%s'\n", spec.urdf, spec.tip);
      return 1;
    }
    fill_configurations(*ps, seed++);
    const size_t first = ops.size();
    add_project_ops(*ps, spec.key, ops);
    std::printf("robot %-5s %s: %d joints, tip frame '%s'\n", spec.key, spec.urdf, ps->model.dof, spec.tip);

#ifdef SUTURE_HAVE_PINOCCHIO
    auto pn = std::make_unique<PinSide>();
    std::string why;
    bool parsed = false;
#ifndef SUTURE_PINOCCHIO_NO_DLOPEN
    parsed = parse_with_pinocchio(urdf, pn->model, why);
#else
    why = "sanitizer build: the wheel's parser library is not loaded";
#endif
    if (parsed) {
      pn->source = "model from Pinocchio's own URDF parser";
    } else {
      pn->model = pin_from_project(ps->model);
      pn->source = "model built programmatically from the project's RobotModel";
      std::printf("  NOTE: %s; Pinocchio's model is built programmatically from the project's RobotModel\n",
                  why.c_str());
    }
    if (!map_pin_side(*ps, *pn, why)) {
      std::printf("MISMATCH %s: the Pinocchio model does not match the project's: %s\n", spec.key, why.c_str());
      failed = true;
    } else {
      const CheckResult r = check_against(*ps, *pn, spec.key);
      print_check(spec.key, *pn, r);
      if (!r.ok()) failed = true;
      if (parsed) {
        // Also validate the programmatic construction (the fallback path) on the same inputs.
        PinSide alt;
        alt.model = pin_from_project(ps->model);
        alt.source = "programmatic model";
        std::string why_alt;
        if (map_pin_side(*ps, alt, why_alt)) {
          const CheckResult ra = check_against(*ps, alt, spec.key);
          print_check(spec.key, alt, ra);
          if (!ra.ok()) failed = true;
        }
      }
      add_pin_ops(*pn, ops, first);
    }
    pin_sides.push_back(std::move(pn));
#endif
    sides.push_back(std::move(ps));
  }

  // Calibration: repetitions per batch so that one project batch lasts about kBatchTargetNs;
  // both sides then run the same number of calls per batch.
  for (Op& op : ops) {
    double best = 1e30;
    for (int i = 0; i < 3; ++i) best = std::min(best, op.project(1));
    if (op.reference) {
      for (int i = 0; i < 3; ++i) best = std::min(best, op.reference(1));
    }
    op.reps = std::max(1, static_cast<int>(kBatchTargetNs / (std::max(best, 1.0) * kConfigs)));
    op.project(op.reps);  // warm-up
    if (op.reference) op.reference(op.reps);
  }

  // Interleaved batches; the project's calls are counted for allocations.
  uint64_t project_allocations = 0;
  uint64_t project_calls = 0;
  for (int b = 0; b < batches; ++b) {
    for (Op& op : ops) {
      auto run_project = [&]() {
        const test_support::AllocationScope scope;
        const double ns = op.project(op.reps);
        project_allocations += scope.allocations();
        project_calls += static_cast<uint64_t>(op.reps) * kConfigs;
        op.project_ns.push_back(ns);
      };
      auto run_reference = [&]() {
        if (op.reference) op.reference_ns.push_back(op.reference(op.reps));
      };
      if (b % 2 == 0) {
        run_project();
        run_reference();
      } else {
        run_reference();
        run_project();
      }
    }
  }

  std::printf("\nmedian ns per call over %d interleaved batches (%d configurations x reps per batch)\n", batches,
              kConfigs);
  std::printf("%-16s %12s %12s %8s %8s\n", "name", "project", reference ? reference : "reference", "ratio",
              "reps");
  for (const Op& op : ops) {
    const double value = median(op.project_ns);
    if (op.reference) {
      const double ref = median(op.reference_ns);
      std::printf("%-16s %12.1f %12.1f %8.2f %8d\n", op.name.c_str(), value, ref, value / ref, op.reps);
    } else {
      std::printf("%-16s %12.1f %12s %8s %8d\n", op.name.c_str(), value, "-", "-", op.reps);
    }
  }

  if (!test_support::allocation_counting_active()) {
    std::printf("allocation gate: not checked (sanitizer build: allocations are not counted)\n");
  } else if (project_allocations != 0) {
    std::printf("allocation gate: FAIL, %llu allocations in %llu timed project calls\n",
                static_cast<unsigned long long>(project_allocations),
                static_cast<unsigned long long>(project_calls));
    failed = true;
  } else {
    std::printf("allocation gate: PASS, 0 allocations in %llu timed project calls\n",
                static_cast<unsigned long long>(project_calls));
  }

  if (!write_json(out_dir, ops, reference)) failed = true;
  if (failed) std::printf("bench_model: FAILED (see MISMATCH / FAIL lines above)\n");
  return failed ? 1 : 0;
}
