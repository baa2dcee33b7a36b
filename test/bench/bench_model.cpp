// Robot-model benchmark: the project's FK, frame Jacobian, RNEA, CRBA and forward dynamics on the
// PSM and MTMR URDFs, timed side by side with Pinocchio in the same run.
//
//   bench_model [--out-dir DIR] [--batches N]
//
// For each robot it loads config/urdf/<robot>.urdf with the project's loader and, when the build
// found Pinocchio (test/bench/pinocchio.mk defines SUTURE_HAVE_PINOCCHIO), builds the same robot
// in Pinocchio: with Pinocchio's own URDF parser (libpinocchio_parsers.so from the pin wheel,
// loaded with dlopen, see parse_with_pinocchio) or, when that library cannot be used,
// programmatically from the project's RobotModel. Every call timed on either side must give the
// same pose, Jacobian, tau, M or qdd (relative error <= 1e-9) on every configuration first.
//
// Timing: a fixed set of random configurations; a batch calls the function once per
// configuration, repeated, for about 2 ms per side, in 8 slices that alternate between the
// project and Pinocchio (their order swapped every slice) so machine noise hits both alike; each
// figure is the median ns per call over all slices of all batches (31 batches by default).
// Where Pinocchio offers several ways to compute the same thing (CRBA in its LOCAL and WORLD
// conventions; forward dynamics by ABA in either convention or by CRBA + nonLinearEffects + its
// sparse Cholesky), every way is timed and the fastest is the reference. The project's timed
// calls must not allocate (counted by test/support/alloc_counter). Writes DIR/model.json
// (test/bench/bench_report.h). Exit status 1 on any mismatch or allocation.
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/model.h"
#include "core/model/urdf_loader.h"
#include "test/bench/bench_report.h"
#include "test/support/alloc_counter.h"

#include <sys/utsname.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/StdVector>
#include <algorithm>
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
// algorithm, a walk over the whole model) are always compiled out, as in any release build of
// Pinocchio. test/bench/pinocchio.mk compiles this file with -O3 -DNDEBUG anyway, Pinocchio's
// release configuration; this guard only matters if someone builds it otherwise.
#ifndef NDEBUG
#define SUTURE_BENCH_UNDEF_NDEBUG
#define NDEBUG
#endif
#include <cassert>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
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

#ifndef SUTURE_PINOCCHIO_OPT
#define SUTURE_PINOCCHIO_OPT "the project's flags"
#endif

namespace {

using namespace suture;

constexpr int kConfigs = 64;             // random configurations per robot
constexpr double kBatchTargetNs = 2e6;   // a batch lasts about this long, for each side
constexpr int kSlices = 8;               // a batch is this many alternating slices per side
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

using BatchFn = std::function<double(int reps)>;   // timed: one batch, ns per call
using EvalFn = std::function<Eigen::MatrixXd(int k)>;  // untimed: the result on configuration k,
                                                        // in the project's joint order

template <class F>
BatchFn make_batch(F call) {
  return [call](int reps) mutable { return run_batch(call, reps); };
}

using bench::median;

// max |a - b| / max |b|: one relative figure for a whole pose, Jacobian, vector or matrix.
[[maybe_unused]] double rel_err(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return INFINITY;
  const double scale = b.cwiseAbs().maxCoeff();
  const double diff = (a - b).cwiseAbs().maxCoeff();
  return scale > 0.0 ? diff / scale : diff;
}

Eigen::MatrixXd pose34(const Mat3& R, const Vec3& p) {
  Eigen::MatrixXd out(3, 4);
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

// One way of computing an operation: timed batches plus an untimed evaluation for the check.
struct Variant {
  std::string call;   // what is called, for the table
  BatchFn batch;
  EvalFn eval;
  std::vector<double> ns;  // ns per call, one per slice
  uint64_t allocations = 0;
};

struct Op {
  std::string name;        // "psm.fk"
  Variant project;
  std::vector<Variant> refs;  // Pinocchio's ways; empty without Pinocchio
  int reps = 1;
  double worst_err = 0.0;  // over every reference variant and configuration
};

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
    // magnitudes (the wrists' inertias are tiny; arbitrary torques give huge qdd).
    inverse_dynamics(m, ps.ws, ps.q[k], ps.qd[k], qdd_target, ps.tau[k]);
  }
  ps.out_vec.setZero(m.dof);
  ps.out_mat.setZero(m.dof, m.dof);
  ps.out_jac.setZero(6, m.dof);
}

// The five operations on the project's side. FK = forward_kinematics + frame_pose; Jacobian =
// forward_kinematics + frame_jacobian(kWorld); RNEA = inverse_dynamics; CRBA = mass_matrix;
// forward dynamics = forward_dynamics.
void add_project_ops(ProjectSide& ps, const char* robot, std::vector<Op>& ops) {
  ProjectSide* p = &ps;
  const RobotModel* m = &ps.model;
  ModelWorkspace* ws = &ps.ws;
  const int tip = ps.tip;
  const int last = m->dof - 1;
  const std::string key = robot;
  auto add = [&ops, &key](const char* op, const char* call, BatchFn batch, EvalFn eval) {
    Op o;
    o.name = key + "." + op;
    o.project.call = call;
    o.project.batch = std::move(batch);
    o.project.eval = std::move(eval);
    ops.push_back(std::move(o));
  };
  add("fk", "forward_kinematics + frame_pose",
      make_batch([p, m, ws, tip](int k) {
        forward_kinematics(*m, *ws, p->q[k]);
        const Pose pose = frame_pose(*m, *ws, tip);
        return pose.p[0] + pose.R(0, 0);
      }),
      [p, m, ws, tip](int k) {
        forward_kinematics(*m, *ws, p->q[k]);
        const Pose pose = frame_pose(*m, *ws, tip);
        return pose34(pose.R, pose.p);
      });
  add("jacobian", "forward_kinematics + frame_jacobian(kWorld)",
      make_batch([p, m, ws, tip, last](int k) {
        forward_kinematics(*m, *ws, p->q[k]);
        frame_jacobian(*m, *ws, tip, JacobianFrame::kWorld, p->out_jac);
        return p->out_jac(0, 0) + p->out_jac(5, last);
      }),
      [p, m, ws, tip](int k) {
        forward_kinematics(*m, *ws, p->q[k]);
        frame_jacobian(*m, *ws, tip, JacobianFrame::kWorld, p->out_jac);
        return Eigen::MatrixXd(p->out_jac);
      });
  add("rnea", "inverse_dynamics",
      make_batch([p, m, ws, last](int k) {
        inverse_dynamics(*m, *ws, p->q[k], p->qd[k], p->qdd[k], p->out_vec);
        return p->out_vec[0] + p->out_vec[last];
      }),
      [p, m, ws](int k) {
        inverse_dynamics(*m, *ws, p->q[k], p->qd[k], p->qdd[k], p->out_vec);
        return Eigen::MatrixXd(p->out_vec);
      });
  add("crba", "mass_matrix",
      make_batch([p, m, ws, last](int k) {
        mass_matrix(*m, *ws, p->q[k], p->out_mat);
        return p->out_mat(0, 0) + p->out_mat(last, last);
      }),
      [p, m, ws](int k) {
        mass_matrix(*m, *ws, p->q[k], p->out_mat);
        return Eigen::MatrixXd(p->out_mat);
      });
  add("fd", "forward_dynamics",
      make_batch([p, m, ws, last](int k) {
        forward_dynamics(*m, *ws, p->q[k], p->qd[k], p->tau[k], p->out_vec);
        return p->out_vec[0] + p->out_vec[last];
      }),
      [p, m, ws](int k) {
        forward_dynamics(*m, *ws, p->q[k], p->qd[k], p->tau[k], p->out_vec);
        return Eigen::MatrixXd(p->out_vec);
      });
}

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
  Eigen::VectorXd work;        // forward dynamics by Cholesky: tau - nle, solved in place

  // Pinocchio's v-ordered vector / matrix in the project's joint order.
  Eigen::MatrixXd to_project(const Eigen::VectorXd& x) const {
    Eigen::MatrixXd out(v_index.size(), 1);
    for (size_t i = 0; i < v_index.size(); ++i) out(i, 0) = x[v_index[i]];
    return out;
  }
  Eigen::MatrixXd to_project_cols(const Eigen::MatrixXd& x) const {
    Eigen::MatrixXd out(x.rows(), v_index.size());
    for (size_t i = 0; i < v_index.size(); ++i) out.col(i) = x.col(v_index[i]);
    return out;
  }
  Eigen::MatrixXd to_project_sym(const Eigen::MatrixXd& upper) const {
    Eigen::MatrixXd M = upper;
    M.triangularView<Eigen::StrictlyLower>() = M.transpose();
    Eigen::MatrixXd out(v_index.size(), v_index.size());
    for (size_t i = 0; i < v_index.size(); ++i) {
      for (size_t j = 0; j < v_index.size(); ++j) out(i, j) = M(v_index[i], v_index[j]);
    }
    return out;
  }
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
  if (axis.isApprox(Vec3::UnitX(), 1e-12)) {
    return revolute ? pin::JointModel(pin::JointModelRX()) : pin::JointModel(pin::JointModelPX());
  }
  if (axis.isApprox(Vec3::UnitY(), 1e-12)) {
    return revolute ? pin::JointModel(pin::JointModelRY()) : pin::JointModel(pin::JointModelPY());
  }
  if (axis.isApprox(Vec3::UnitZ(), 1e-12)) {
    return revolute ? pin::JointModel(pin::JointModelRZ()) : pin::JointModel(pin::JointModelPZ());
  }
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
  // Pinocchio writes only the columns of the joints that support the frame; the others stay 0.
  pn.jac = pin::Data::Matrix6x::Zero(6, pn.model.nv);
  pn.work = Eigen::VectorXd::Zero(pn.model.nv);
  return true;
}

// Pinocchio's ways of computing each operation, in the order of add_project_ops. FK =
// forwardKinematics + updateFramePlacement; Jacobian = computeFrameJacobian (its own FK over the
// frame's supporting joints, then the Jacobian) in LOCAL_WORLD_ALIGNED, which is the project's
// kWorld; RNEA = rnea; CRBA = crba (Pinocchio fills the upper triangle only); forward dynamics =
// aba, or crba + nonLinearEffects + cholesky::decompose/solve, the project's own method.
std::vector<std::vector<Variant>> pin_variants(PinSide& pn) {
  PinSide* p = &pn;
  const pin::Model* pm = &pn.model;
  pin::Data* d = pn.data.get();
  const pin::FrameIndex tip = pn.tip;
  const int last = pn.model.nv - 1;
  auto v = [](const char* call, BatchFn batch, EvalFn eval) {
    Variant out;
    out.call = call;
    out.batch = std::move(batch);
    out.eval = std::move(eval);
    return out;
  };
  std::vector<std::vector<Variant>> ops(5);
  ops[0].push_back(v("forwardKinematics + updateFramePlacement",
                     make_batch([p, pm, d, tip](int k) {
                       pin::forwardKinematics(*pm, *d, p->q[k]);
                       const pin::SE3& oMf = pin::updateFramePlacement(*pm, *d, tip);
                       return oMf.translation()[0] + oMf.rotation()(0, 0);
                     }),
                     [p, pm, d, tip](int k) {
                       pin::forwardKinematics(*pm, *d, p->q[k]);
                       const pin::SE3& oMf = pin::updateFramePlacement(*pm, *d, tip);
                       return pose34(oMf.rotation(), oMf.translation());
                     }));
  ops[1].push_back(v("computeFrameJacobian(LOCAL_WORLD_ALIGNED)",
                     make_batch([p, pm, d, tip, last](int k) {
                       pin::computeFrameJacobian(*pm, *d, p->q[k], tip, pin::LOCAL_WORLD_ALIGNED, p->jac);
                       return p->jac(0, 0) + p->jac(5, last);
                     }),
                     [p, pm, d, tip](int k) {
                       pin::computeFrameJacobian(*pm, *d, p->q[k], tip, pin::LOCAL_WORLD_ALIGNED, p->jac);
                       return p->to_project_cols(p->jac);
                     }));
  ops[2].push_back(v("rnea",
                     make_batch([p, pm, d, last](int k) {
                       const Eigen::VectorXd& tau = pin::rnea(*pm, *d, p->q[k], p->v[k], p->a[k]);
                       return tau[0] + tau[last];
                     }),
                     [p, pm, d](int k) { return p->to_project(pin::rnea(*pm, *d, p->q[k], p->v[k], p->a[k])); }));
  for (const pin::Convention c : {pin::Convention::LOCAL, pin::Convention::WORLD}) {
    const char* name = c == pin::Convention::LOCAL ? "crba(LOCAL)" : "crba(WORLD)";
    ops[3].push_back(v(name,
                       make_batch([p, pm, d, last, c](int k) {
                         const Eigen::MatrixXd& M = pin::crba(*pm, *d, p->q[k], c);
                         return M(0, 0) + M(last, last);
                       }),
                       [p, pm, d, c](int k) { return p->to_project_sym(pin::crba(*pm, *d, p->q[k], c)); }));
  }
  for (const pin::Convention c : {pin::Convention::LOCAL, pin::Convention::WORLD}) {
    const char* name = c == pin::Convention::LOCAL ? "aba(LOCAL)" : "aba(WORLD)";
    ops[4].push_back(v(name,
                       make_batch([p, pm, d, last, c](int k) {
                         const Eigen::VectorXd& qdd = pin::aba(*pm, *d, p->q[k], p->v[k], p->tau[k], c);
                         return qdd[0] + qdd[last];
                       }),
                       [p, pm, d, c](int k) { return p->to_project(pin::aba(*pm, *d, p->q[k], p->v[k], p->tau[k], c)); }));
  }
  auto cholesky_fd = [p, pm, d](int k) -> const Eigen::VectorXd& {
    pin::crba(*pm, *d, p->q[k], pin::Convention::WORLD);
    pin::nonLinearEffects(*pm, *d, p->q[k], p->v[k]);
    pin::cholesky::decompose(*pm, *d);
    p->work = p->tau[k] - d->nle;
    pin::cholesky::solve(*pm, *d, p->work);
    return p->work;
  };
  ops[4].push_back(v("crba + nonLinearEffects + cholesky",
                     make_batch([cholesky_fd, last](int k) {
                       const Eigen::VectorXd& qdd = cholesky_fd(k);
                       return qdd[0] + qdd[last];
                     }),
                     [p, cholesky_fd](int k) { return p->to_project(cholesky_fd(k)); }));
  return ops;
}

// Compares every variant with the project on every configuration; prints the exact case of any
// mismatch. Returns false on a mismatch.
bool check_op(Op& op, const ProjectSide& ps, const std::vector<Variant>& refs) {
  bool ok = true;
  const int n = ps.model.dof;
  for (const Variant& ref : refs) {
    double worst = 0.0;
    int worst_k = 0;
    Eigen::MatrixXd worst_project, worst_ref;
    for (int k = 0; k < kConfigs; ++k) {
      const Eigen::MatrixXd a = op.project.eval(k);
      const Eigen::MatrixXd b = ref.eval(k);
      const double e = rel_err(a, b);
      if (k == 0 || e > worst || std::isnan(e)) {
        worst = e;
        worst_k = k;
        worst_project = a;
        worst_ref = b;
      }
    }
    op.worst_err = std::max(op.worst_err, worst);
    if (worst <= kTolerance) continue;
    ok = false;
    const int k = worst_k;
    const Eigen::IOFormat fmt(Eigen::FullPrecision, 0, ", ", "\n", "    [", "]");
    std::printf("MISMATCH %s: project %s vs Pinocchio %s: relative error %.3e > %.0e at configuration %d\n",
                op.name.c_str(), op.project.call.c_str(), ref.call.c_str(), worst, kTolerance, k);
    auto print_vec = [n](const char* label, const JointVector& x) {
      std::printf("  %-4s=", label);
      for (int i = 0; i < n; ++i) std::printf(" %.17g", x[i]);
      std::printf("\n");
    };
    print_vec("q", ps.q[k]);
    print_vec("qd", ps.qd[k]);
    print_vec("qdd", ps.qdd[k]);
    print_vec("tau", ps.tau[k]);
    std::fflush(stdout);
    std::cout << "  project:\n" << worst_project.format(fmt) << "\n  pinocchio:\n" << worst_ref.format(fmt) << "\n";
    std::cout.flush();
  }
  return ok;
}
#endif  // SUTURE_HAVE_PINOCCHIO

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

// The reference figure of an op: its fastest Pinocchio variant (by median); -1 without one.
int fastest_ref(const Op& op) {
  int best = -1;
  for (size_t i = 0; i < op.refs.size(); ++i) {
    if (best < 0 || median(op.refs[i].ns) < median(op.refs[best].ns)) best = static_cast<int>(i);
  }
  return best;
}

bool write_json(const std::string& dir, const std::vector<Op>& ops) {
  std::vector<bench::Figure> figures;
  for (const Op& op : ops) {
    bench::Figure f;
    f.name = op.name;
    f.unit = "ns";
    f.value = median(op.project.ns);
    const int best = fastest_ref(op);
    if (best >= 0) {
      f.reference = "pinocchio";
      f.reference_value = median(op.refs[best].ns);
      f.ratio = f.value / f.reference_value;
    }
    figures.push_back(f);
  }
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  return bench::write_figures(dir + "/model.json", figures);
}

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--out-dir DIR] [--batches N]\n", argv0);
  return 2;
}

// Runs one slice of a variant's batch, counting its allocations.
void timed_slice(Variant& v, int reps) {
  const test_support::AllocationScope scope;
  const double ns = v.batch(reps);
  v.allocations += scope.allocations();
  v.ns.push_back(ns);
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
  std::printf("project: libsuture_core as the Makefile builds it\n");
  bool failed = false;
#ifdef SUTURE_HAVE_PINOCCHIO
  std::printf("reference: Pinocchio %s, header-only algorithms compiled in this binary with %s, Eigen %d.%d.%d\n",
              PINOCCHIO_VERSION, SUTURE_PINOCCHIO_OPT, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
  std::vector<std::unique_ptr<PinSide>> pin_sides;
#else
  std::printf("reference: Pinocchio NOT AVAILABLE (the pip package `pin` was not found when this was built;\n"
              "           run tools/install_bench_deps.sh and rebuild); timing the project only\n");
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
    [[maybe_unused]] const size_t first = ops.size();
    add_project_ops(*ps, spec.key, ops);
    std::printf("robot %s: %s, %d joints, tip frame '%s'\n", spec.key, spec.urdf, ps->model.dof, spec.tip);

#ifdef SUTURE_HAVE_PINOCCHIO
    auto pn = std::make_unique<PinSide>();
    std::string why;
    bool parsed = false;
#ifndef SUTURE_PINOCCHIO_NO_DLOPEN
    parsed = parse_with_pinocchio(urdf, pn->model, why);
#else
    why = "built with SUTURE_PINOCCHIO_NO_DLOPEN: the wheel's parser library is not loaded";
#endif
    if (parsed) {
      pn->source = "Pinocchio's own URDF parser (libpinocchio_parsers.so)";
    } else {
      pn->model = pin_from_project(ps->model);
      pn->source = "built programmatically from the project's RobotModel";
      std::printf("  NOTE: %s\n", why.c_str());
    }
    std::printf("  Pinocchio model: %s\n", pn->source.c_str());
    if (!map_pin_side(*ps, *pn, why)) {
      std::printf("MISMATCH %s: the Pinocchio model does not match the project's: %s\n", spec.key, why.c_str());
      failed = true;
    } else {
      std::vector<std::vector<Variant>> refs = pin_variants(*pn);
      bool all_ok = true;
      for (size_t i = 0; i < refs.size(); ++i) {
        Op& op = ops[first + i];
        if (check_op(op, *ps, refs[i])) {
          op.refs = std::move(refs[i]);
        } else {
          all_ok = false;  // a variant that disagrees is not timed as a reference
        }
      }
      // The programmatic construction (the fallback) is checked too, on the same inputs.
      PinSide alt;
      alt.model = pin_from_project(ps->model);
      std::string why_alt;
      double alt_worst = 0.0;
      if (parsed && map_pin_side(*ps, alt, why_alt)) {
        std::vector<std::vector<Variant>> alt_refs = pin_variants(alt);
        for (size_t i = 0; i < alt_refs.size(); ++i) {
          Op probe;
          probe.name = ops[first + i].name + " (programmatic Pinocchio model)";
          probe.project = ops[first + i].project;
          if (!check_op(probe, *ps, alt_refs[i])) all_ok = false;
          alt_worst = std::max(alt_worst, probe.worst_err);
        }
      }
      std::printf("  check vs Pinocchio, max relative error over %d configurations:", kConfigs);
      for (size_t i = first; i < ops.size(); ++i) {
        std::printf(" %s %.1e", ops[i].name.c_str() + std::strlen(spec.key) + 1, ops[i].worst_err);
      }
      if (parsed) std::printf("; programmatic model %.1e", alt_worst);
      std::printf(" -> %s (tolerance %.0e)\n", all_ok ? "PASS" : "FAIL", kTolerance);
      if (!all_ok) failed = true;
    }
    pin_sides.push_back(std::move(pn));
#endif
    sides.push_back(std::move(ps));
  }

  // Calibration: repetitions per slice so that the fastest side's batch (kSlices slices) lasts
  // about kBatchTargetNs; every side then runs the same number of calls.
  for (Op& op : ops) {
    double best = 1e30;
    for (int i = 0; i < 3; ++i) best = std::min(best, op.project.batch(1));
    for (Variant& r : op.refs) {
      for (int i = 0; i < 3; ++i) best = std::min(best, r.batch(1));
    }
    op.reps = std::max(1, static_cast<int>(kBatchTargetNs / (std::max(best, 1.0) * kConfigs * kSlices)));
    op.project.batch(op.reps);  // warm-up
    for (Variant& r : op.refs) r.batch(op.reps);
  }

  // Interleaved batches. Within a batch the sides alternate slice by slice (project, then each
  // Pinocchio way, the order reversed every slice), so that load from elsewhere on the machine
  // lands on both sides alike; every slice is one sample, and the figure is the median over all
  // of them, which also drops the slices that the scheduler cut into (this VM time-slices in
  // 4 ms ticks when busy).
  for (int b = 0; b < batches; ++b) {
    for (Op& op : ops) {
      for (int slice = 0; slice < kSlices; ++slice) {
        if ((b + slice) % 2 == 0) {
          timed_slice(op.project, op.reps);
          for (Variant& r : op.refs) timed_slice(r, op.reps);
        } else {
          for (auto r = op.refs.rbegin(); r != op.refs.rend(); ++r) timed_slice(*r, op.reps);
          timed_slice(op.project, op.reps);
        }
      }
    }
  }

  std::printf("\nmedian ns per call over %d slices per side (%d batches x %d alternating slices of %d configurations x reps)\n",
              batches * kSlices, batches, kSlices, kConfigs);
  std::printf("%-15s %10s %10s %7s  %s\n", "name", "project", "pinocchio", "ratio", "fastest Pinocchio call (others)");
  uint64_t project_allocations = 0, project_calls = 0, ref_allocations = 0;
  for (const Op& op : ops) {
    const double value = median(op.project.ns);
    project_allocations += op.project.allocations;
    project_calls += static_cast<uint64_t>(op.reps) * kConfigs * op.project.ns.size();
    const int best = fastest_ref(op);
    if (best < 0) {
      std::printf("%-15s %10.1f %10s %7s\n", op.name.c_str(), value, "-", "-");
      continue;
    }
    const double ref = median(op.refs[best].ns);
    std::string others;
    for (size_t i = 0; i < op.refs.size(); ++i) {
      ref_allocations += op.refs[i].allocations;
      if (static_cast<int>(i) == best) continue;
      char buf[160];
      std::snprintf(buf, sizeof buf, "%s%s %.0f", others.empty() ? "" : ", ", op.refs[i].call.c_str(),
                    median(op.refs[i].ns));
      others += buf;
    }
    std::printf("%-15s %10.1f %10.1f %7.2f  %s%s%s%s\n", op.name.c_str(), value, ref, value / ref,
                op.refs[best].call.c_str(), others.empty() ? "" : " (", others.c_str(), others.empty() ? "" : ")");
  }

  if (!test_support::allocation_counting_active()) {
    std::printf("allocation gate: not checked (sanitizer build: allocations are not counted)\n");
  } else if (project_allocations != 0) {
    std::printf("allocation gate: FAIL, %llu allocations in %llu timed project calls\n",
                static_cast<unsigned long long>(project_allocations),
                static_cast<unsigned long long>(project_calls));
    failed = true;
  } else {
    std::printf("allocation gate: PASS, 0 allocations in %llu timed project calls (Pinocchio's calls: %llu)\n",
                static_cast<unsigned long long>(project_calls), static_cast<unsigned long long>(ref_allocations));
  }

  if (!write_json(out_dir, ops)) failed = true;
  if (failed) std::printf("bench_model: FAILED (see the MISMATCH / FAIL lines above)\n");
  return failed ? 1 : 0;
}
