// Simulation benchmark: the cost of one control period of the simulated HAL ("sim") with the four
// arms of config/default.json at its rate and sub-steps, as the loop pays it: read + write +
// sleep_until (which runs the sub-steps). Set-ups: the arms alone; the arms with the world
// (tissue contact, needle, trocar sensor); and the arms with the world and the needle inserted
// (driven along its circle into the tissue to mid-bite before the timing, then resting in its
// channel, so that every world step evaluates the needle-tissue law), at one sub-step, per 1 ms
// period (config/default.json) and per the study's 5 ms period (config/study.json). The
// controller side is trivial and outside the timing: the MTMs get their gravity torques, the
// PSMs a slowly moving position set point.
//
//   bench_sim [--out-dir DIR] [--batches N] [--cpu-time]
//
// --cpu-time times each batch with the thread's CPU clock (CLOCK_THREAD_CPUTIME_ID) instead of
// the wall clock: on a shared, loaded machine the wall clock also counts the time the process
// waits for a core, which can double a figure; the CPU time is what the simulation itself costs.
//
// Figures: the median over batches (each batch = 200 periods) of the wall time (or CPU time) per
// period, and the resulting speed as a multiple of real time, against the project's goal of
// 200x real time (ratio = speed / 200; above 1 meets the goal). Also the cost of one sub-step of one arm, and,
// whatever the configuration says, the speed with one sub-step per period (the implicit
// integrator is stable there) and with four (arms alone, and with the world). Then the model
// call each arm sub-step makes, joint_space_dynamics (M, C qd + g and g from one kinematics
// pass), against the two separate calls it replaces (mass_matrix + inverse_dynamics with
// qdd = 0): ns per call, averaged over the four arms at random states, batches alternating.
// Last, when the build found MuJoCo (test/bench/mujoco.mk), the four arms stepped by the
// project and by MuJoCo in the same run, at 1 ms and 5 ms (test/bench/bench_sim_mujoco.h):
// M(q) and qdd must agree to 1e-6 first; rows "reference": "mujoco", ratio = project / MuJoCo.
// Writes DIR/sim.json. Exit status 1 if a timed period or model call allocates, or if the
// project and MuJoCo disagree.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include "app/run_config.h"
#include "core/model/dynamics.h"
#include "core/robot/arm_set.h"
#include "sim_hal/sim_backend.h"
#include "test/bench/bench_report.h"
#include "test/bench/bench_setup.h"
#include "test/support/alloc_counter.h"
#include "test/bench/bench_sim_mujoco.h"

using namespace suture;

namespace {

constexpr int kPeriodsPerBatch = 200;

bool g_cpu_time = false;  // --cpu-time

// The batch timer: wall clock, or with --cpu-time this thread's CPU time.
double batch_clock_ns() {
  if (!g_cpu_time) return bench::now_ns();
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
}
constexpr double kGoalSpeed = 200.0;  // x real time: the project's goal for the simulated loop

struct Result {
  double period_ns = NAN;  // median wall time of one simulated period
  uint64_t allocations = 0;
  double needle_inserted_m = NAN;  // after the timed periods (needle_inserted only)
  int needle_holder = -1;
};

// Set-up of the "needle inserted" world: nobody holds the needle; it is driven by the world's
// ideal grasp along its own circle from just above the entry mark to mid-bite (0.5 mrad per
// 1 ms step), and left there, embedded in its cut channel. Exits when it is not embedded.
void insert_needle_to_mid_bite(sim::World& world) {
  const sim::TissueState& t = world.tissue();
  const double radius = world.params().needle.radius_m;
  const double chord = (t.insertion_mark_world - t.extraction_mark_world).norm();
  const double half_base_angle = std::asin(chord / (2.0 * radius));
  const Vec3 center = 0.5 * (t.insertion_mark_world + t.extraction_mark_world) +
                      Vec3(0.0, 0.0, radius * std::cos(half_base_angle));
  const double entry = half_base_angle - M_PI / 2.0, exit = -M_PI / 2.0 - half_base_angle;
  const double rate = 0.5;  // rad/s, about the circle normal (y)
  auto needle_at = [&](double alpha) {
    return Pose{Eigen::AngleAxisd(-alpha, Vec3::UnitY()).toRotationMatrix(), center};
  };
  for (double alpha = entry + 0.05; alpha > 0.5 * (entry + exit); alpha -= rate * 1e-3) {
    world.drive_needle(needle_at(alpha), Vec3::Zero(), Vec3(0.0, rate, 0.0), 1e-3);
  }
  if (!(world.needle().inserted_length_m > 0.0)) {
    std::fprintf(stderr, "bench_sim: the needle set-up left it outside the tissue\n");
    std::exit(1);
  }
}

Result time_periods(const RunConfig& config, const ArmSet& arms, bool with_world, int substeps, int batches,
                    bool needle_inserted = false) {
  Result result;
  static sim::SimBackendConfig sim_config;
  sim_config = sim::sim_backend_config_from(config);
  sim_config.with_world = with_world;
  sim_config.substeps = substeps;
  if (needle_inserted) sim_config.world_params.grasp.initial_holder = -1;
  hal_backend* backend = nullptr;
  hal_error error{};
  if (sim_hal_methods.open(&sim_config, &backend, &error) != 0) {
    std::fprintf(stderr, "bench_sim: %s\n", error.message);
    std::exit(1);
  }
  sim::SimBackend* sim = sim::sim_backend(backend);
  const int64_t period = sim->period_ns();
  if (needle_inserted) insert_needle_to_mid_bite(*sim->world());

  // The commands: MTMs float (effort = g at the start pose), PSMs follow a slow sine on insertion.
  hal_output_frame out;
  std::memset(&out, 0, sizeof out);
  static ModelWorkspace ws;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms.present[a]) continue;
    hal_arm_output& cmd = out.arm[a];
    cmd.amplifier_enable = 1;
    const JointVector& q = sim->arm(a).position();
    if (arm_is_master(a)) {
      JointVector g;
      gravity_torques(arms.model[a], ws, q, g);
      cmd.mode = HAL_MODE_EFFORT;
      for (int i = 0; i < q.size(); ++i) cmd.effort[i] = g[i];
    } else {
      cmd.mode = HAL_MODE_POSITION;
      for (int i = 0; i < q.size(); ++i) cmd.position[i] = q[i];
    }
  }
  const double insertion0 = out.arm[HAL_ARM_PSM1].position[2];
  const double tick_s = static_cast<double>(period) * 1e-9;

  hal_input_frame in;
  std::vector<double> per_period;
  per_period.reserve(batches);
  long tick = 0;
  auto run_batch = [&]() {
    for (int k = 0; k < kPeriodsPerBatch; ++k, ++tick) {
      sim_hal_methods.read(backend, &in);
      const double insertion = insertion0 + 0.01 * std::sin(2.0 * M_PI * 0.5 * tick * tick_s);
      out.arm[HAL_ARM_PSM1].position[2] = insertion;
      out.arm[HAL_ARM_PSM2].position[2] = insertion;
      out.sequence = in.sequence;
      sim_hal_methods.write(backend, &out);
      sim_hal_methods.sleep_until(backend, sim_hal_methods.now_ns(backend) + period);
    }
  };
  run_batch();  // warm up
  {
    const test_support::AllocationScope scope;
    for (int b = 0; b < batches; ++b) {
      const double t0 = batch_clock_ns();
      run_batch();
      per_period.push_back((batch_clock_ns() - t0) / kPeriodsPerBatch);
    }
    result.allocations = scope.allocations();
  }
  if (needle_inserted) {
    const sim::NeedleState& needle = sim->world()->needle();
    result.needle_inserted_m = needle.inserted_length_m;
    result.needle_holder = needle.holder;
  }
  sim_hal_methods.close(backend);
  result.period_ns = bench::median(per_period);
  return result;
}

// ns per call of the old per-sub-step model work (mass_matrix + inverse_dynamics) and of the fused
// joint_space_dynamics, averaged over the present arms, median over batches that alternate.
struct ModelTiming {
  double separate_ns = NAN, fused_ns = NAN;
  uint64_t allocations = 0;
};

ModelTiming time_model_calls(const ArmSet& arms, int batches) {
  constexpr int kStates = 64, kReps = 20;
  static JointVector q[HAL_ARM_COUNT][kStates], qd[HAL_ARM_COUNT][kStates];
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int present = 0;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms.present[a]) continue;
    ++present;
    const int n = arms.model[a].dof;
    for (int k = 0; k < kStates; ++k) {
      q[a][k].resize(n);
      qd[a][k].resize(n);
      for (int i = 0; i < n; ++i) {
        q[a][k][i] = u(rng);
        qd[a][k][i] = u(rng);
      }
    }
  }
  static ModelWorkspace ws;
  JointMatrix M;
  JointVector bias, gravity;
  const JointVector zero = JointVector::Zero(kMaxJoints);
  volatile double sink = 0.0;
  auto separate = [&]() {
    for (int r = 0; r < kReps; ++r) {
      for (int a = 0; a < HAL_ARM_COUNT; ++a) {
        if (!arms.present[a]) continue;
        const JointVector z = zero.head(arms.model[a].dof);
        for (int k = 0; k < kStates; ++k) {
          mass_matrix(arms.model[a], ws, q[a][k], M);
          inverse_dynamics(arms.model[a], ws, q[a][k], qd[a][k], z, bias);
          sink = sink + M(0, 0) + bias[0];
        }
      }
    }
  };
  auto fused = [&]() {
    for (int r = 0; r < kReps; ++r) {
      for (int a = 0; a < HAL_ARM_COUNT; ++a) {
        if (!arms.present[a]) continue;
        for (int k = 0; k < kStates; ++k) {
          joint_space_dynamics(arms.model[a], ws, q[a][k], qd[a][k], M, bias, gravity);
          sink = sink + M(0, 0) + bias[0];
        }
      }
    }
  };
  const double calls = static_cast<double>(kReps) * kStates * (present > 0 ? present : 1);
  std::vector<double> t_separate, t_fused;
  t_separate.reserve(batches);
  t_fused.reserve(batches);
  separate();
  fused();
  const test_support::AllocationScope scope;
  for (int b = 0; b < batches; ++b) {
    double t0 = batch_clock_ns();
    separate();
    t_separate.push_back((batch_clock_ns() - t0) / calls);
    t0 = batch_clock_ns();
    fused();
    t_fused.push_back((batch_clock_ns() - t0) / calls);
  }
  ModelTiming timing;
  timing.allocations = scope.allocations();
  timing.separate_ns = bench::median(t_separate);
  timing.fused_ns = bench::median(t_fused);
  return timing;
}

int batches_from_args(int argc, char** argv) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--batches") return std::max(1, std::atoi(argv[i + 1]));
  }
  return 40;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string out_dir = bench::out_dir_from_args(argc, argv);
  const int batches = batches_from_args(argc, argv);
  for (int i = 1; i < argc; ++i) g_cpu_time = g_cpu_time || std::string(argv[i]) == "--cpu-time";
  static RunConfig config;
  static ArmSet arms;
  if (!bench::load_shipped_arms(config, arms, "bench_sim")) return 1;
  int arm_count = 0;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) arm_count += arms.present[a] ? 1 : 0;

  const Result bare = time_periods(config, arms, false, config.sim.substeps, batches);
  const Result world = time_periods(config, arms, true, config.sim.substeps, batches);
  const Result single = time_periods(config, arms, false, 1, batches);
  const Result four = time_periods(config, arms, false, 4, batches);
  const Result world_four = time_periods(config, arms, true, 4, batches);
  const Result needle = time_periods(config, arms, true, 1, batches, true);
  // The study's 5 ms period (config/study.json: 200 Hz, one sub-step).
  static RunConfig study;
  {
    ConfigErrors errors;
    if (!load_config(SUTURE_SOURCE_DIR "/config/study.json", &study, &errors)) {
      errors.print(stderr);
      return 1;
    }
  }
  static ArmSet study_arms;
  std::string arm_error;
  if (!load_arm_set(study, &study_arms, &arm_error)) {
    std::fprintf(stderr, "bench_sim: %s\n", arm_error.c_str());
    return 1;
  }
  const Result study_bare = time_periods(study, study_arms, false, 1, batches);
  const Result study_needle = time_periods(study, study_arms, true, 1, batches, true);
  const ModelTiming model = time_model_calls(arms, batches);
  const double period_ns = 1e9 / config.loop.rate_hz;
  const double substeps = config.sim.substeps;

  std::vector<bench::Figure> figures;
  figures.push_back({"sim.period", "ns", bare.period_ns, "real time", period_ns, bare.period_ns / period_ns});
  figures.push_back({"sim.speed", "x realtime", period_ns / bare.period_ns, "goal", kGoalSpeed,
                     period_ns / bare.period_ns / kGoalSpeed});
  figures.push_back({"sim.arm_substep", "ns", bare.period_ns / (substeps * arm_count), "", NAN, NAN});
  figures.push_back({"sim_world.period", "ns", world.period_ns, "real time", period_ns, world.period_ns / period_ns});
  figures.push_back({"sim_world.speed", "x realtime", period_ns / world.period_ns, "goal", kGoalSpeed,
                     period_ns / world.period_ns / kGoalSpeed});
  figures.push_back({"sim_1substep.speed", "x realtime", period_ns / single.period_ns, "goal", kGoalSpeed,
                     period_ns / single.period_ns / kGoalSpeed});
  figures.push_back({"sim_4substeps.speed", "x realtime", period_ns / four.period_ns, "goal", kGoalSpeed,
                     period_ns / four.period_ns / kGoalSpeed});
  figures.push_back({"sim_world_4substeps.speed", "x realtime", period_ns / world_four.period_ns, "goal", kGoalSpeed,
                     period_ns / world_four.period_ns / kGoalSpeed});
  figures.push_back({"model.joint_space_dynamics", "ns", model.fused_ns, "mass_matrix+inverse_dynamics",
                     model.separate_ns, model.fused_ns / model.separate_ns});
  auto period_rows = [&figures](const std::string& key, const Result& r, double period) {
    figures.push_back({key + ".period", "ns", r.period_ns, "real time", period, r.period_ns / period});
    figures.push_back({key + ".speed", "x realtime", period / r.period_ns, "goal", kGoalSpeed,
                       period / r.period_ns / kGoalSpeed});
  };
  period_rows("sim_world_needle_1ms", needle, period_ns);
  const double study_period_ns = 1e9 / study.loop.rate_hz;
  period_rows("sim_5ms", study_bare, study_period_ns);
  period_rows("sim_world_needle_5ms", study_needle, study_period_ns);
  std::printf("needle inserted: %.1f mm embedded after the 1 ms runs, %.1f mm after the 5 ms runs "
              "(holder %d / %d; -1 = free, resting in its channel)\n",
              needle.needle_inserted_m * 1e3, study_needle.needle_inserted_m * 1e3, needle.needle_holder,
              study_needle.needle_holder);

  // The MuJoCo peer, same run: the four arms at 1 ms (default.json) and at 5 ms (study.json).
  bool peer_ok = run_mujoco_peer(config, "1ms", batches, batch_clock_ns, figures);
  peer_ok = run_mujoco_peer(study, "5ms", batches, batch_clock_ns, figures) && peer_ok;

  const uint64_t allocations =
      bare.allocations + world.allocations + single.allocations + four.allocations + world_four.allocations +
      needle.allocations + study_bare.allocations + study_needle.allocations + model.allocations;
  figures.push_back({"allocations", "count", static_cast<double>(allocations), "", NAN, NAN});
  std::printf("bench_sim: %d arms at %.0f Hz, %d sub-steps per period, %d batches of %d periods "
              "(read + write + sleep_until), %s\n",
              arm_count, config.loop.rate_hz, config.sim.substeps, batches, kPeriodsPerBatch,
              g_cpu_time ? "thread CPU time" : "wall time");
  bench::print_figures(figures);
  if (!bench::write_figures(out_dir + "/sim.json", figures)) return 1;
  if (allocations != 0) {
    std::fprintf(stderr, "bench_sim: the simulated periods allocated\n");
    return 1;
  }
  if (!peer_ok) {
    std::fprintf(stderr, "bench_sim: the MuJoCo peer comparison failed (see the lines above)\n");
    return 1;
  }
  return 0;
}
