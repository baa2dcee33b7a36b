// Loop benchmark: the controller tick without the simulation, the simulation period without the
// controller, and the two together, for the four arms at the configured rate (config/default.json).
// Figures: median and p99 ns per tick, and the simulation's speed as a multiple of real time
// against the project's goal of 200x. Writes DIR/loop.json. Exit 1 if anything allocates.
#include <cstdio>
#include <string>
#include <vector>

#include "app/run_config.h"
#include "core/control/gravity_hold.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"
#include "sim_hal/sim_backend.h"
#include "test/bench/bench_report.h"
#include "test/bench/bench_setup.h"
#include "test/support/alloc_counter.h"

using namespace suture;

namespace {

// A backend that returns one prepared frame instantly: isolates the tick's own cost.
struct FrozenBackend {
  hal_input_frame frame{};
  int64_t now = 0;
};
int frozen_read(hal_backend* b, hal_input_frame* in) {
  auto* f = reinterpret_cast<FrozenBackend*>(b);
  *in = f->frame;
  ++f->frame.sequence;
  return 0;
}
int frozen_write(hal_backend*, const hal_output_frame*) { return 0; }
int64_t frozen_now(hal_backend* b) { return reinterpret_cast<FrozenBackend*>(b)->now; }
void frozen_sleep(hal_backend* b, int64_t deadline) { reinterpret_cast<FrozenBackend*>(b)->now = deadline; }
void frozen_faults(hal_backend*, hal_fault_report* r) { *r = hal_fault_report{}; }
void frozen_close(hal_backend*) {}
const hal_methods kFrozen = {HAL_INTERFACE_VERSION_MIN, "frozen", nullptr, frozen_read, frozen_write,
                             frozen_now, frozen_sleep, frozen_faults, frozen_close,
                             nullptr};  // a version-1 table: no capabilities

}  // namespace

int main(int argc, char** argv) {
  const std::string out_dir = bench::out_dir_from_args(argc, argv);
  static RunConfig config;
  static ArmSet arms;
  if (!bench::load_shipped_arms(config, arms, "bench_loop")) return 1;
  static GravityHoldController controller;
  controller.arms = &arms;
  LoopCallbacks callbacks;
  callbacks.context = &controller;
  callbacks.controller = gravity_hold_tick;
  LoopSettings settings;
  settings.rate_hz = config.loop.rate_hz;

  // 1. The tick alone.
  static FrozenBackend frozen;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    frozen.frame.arm[a].present = 1;
    frozen.frame.arm[a].axis_count = static_cast<uint8_t>(arms.model[a].dof);
    for (int i = 0; i < HAL_MAX_AXES; ++i) frozen.frame.arm[a].position[i] = 0.05 * (i + 1);
  }
  static ControlLoop tick_loop;
  tick_loop.start(hal_handle{&kFrozen, reinterpret_cast<hal_backend*>(&frozen)}, settings, callbacks);
  const int kTicks = 20000;
  std::vector<double> tick_ns;
  tick_ns.reserve(kTicks);
  tick_loop.run(1000);  // warm caches
  uint64_t allocations = 0;
  {
    const test_support::AllocationScope scope;
    for (int k = 0; k < kTicks; ++k) {
      const double t0 = bench::now_ns();
      tick_loop.step();
      tick_ns.push_back(bench::now_ns() - t0);
    }
    allocations += scope.allocations();  // tick_ns was reserved: pushes do not allocate
  }

  // 2. The simulation period alone, and 3. loop and simulation together.
  hal_error hal_err{};
  hal_backend* sim_handle = nullptr;
  static sim::SimBackendConfig sim_config;
  sim_config = sim::sim_backend_config_from(config);
  if (sim_hal_methods.open(&sim_config, &sim_handle, &hal_err) != 0) {
    std::fprintf(stderr, "sim: %s\n", hal_err.message);
    return 1;
  }
  sim::SimBackend* sim = sim::sim_backend(sim_handle);
  const int64_t period = sim->period_ns();
  std::vector<double> sim_batches, loop_batches;
  sim_batches.reserve(15);  // reserved: the counted region must not allocate for the figures
  loop_batches.reserve(15);
  const int kBatch = 500;
  static ControlLoop sim_loop;
  sim_loop.start(hal_handle{&sim_hal_methods, sim_handle}, settings, callbacks);
  {
    const test_support::AllocationScope scope;
    for (int b = 0; b < 15; ++b) {
      double t0 = bench::now_ns();
      for (int k = 0; k < kBatch; ++k) sim->advance_to(sim->now_ns() + period);
      sim_batches.push_back((bench::now_ns() - t0) / kBatch);
      t0 = bench::now_ns();
      sim_loop.run(kBatch);
      loop_batches.push_back((bench::now_ns() - t0) / kBatch);
    }
    allocations += scope.allocations();
  }
  sim_hal_methods.close(sim_handle);

  const double period_ns = 1e9 / settings.rate_hz;
  const double sim_ns = bench::median(sim_batches), loop_ns = bench::median(loop_batches);
  std::vector<bench::Figure> figures;
  figures.push_back({"tick.median", "ns", bench::median(tick_ns), "", NAN, NAN});
  figures.push_back({"tick.p99", "ns", bench::percentile(tick_ns, 99.0), "", NAN, NAN});
  // The simulation as this loop drives it (masters in effort mode, slaves holding); bench_sim
  // times it with the arms at rest.
  figures.push_back({"sim_under_gravity_hold.period", "ns", sim_ns, "control period", period_ns, sim_ns / period_ns});
  figures.push_back({"sim_under_gravity_hold.speed", "x realtime", period_ns / sim_ns, "goal", 200.0,
                     period_ns / sim_ns / 200.0});
  figures.push_back({"loop_and_sim.speed", "x realtime", period_ns / loop_ns, "goal", 200.0,
                     period_ns / loop_ns / 200.0});
  figures.push_back({"allocations", "count", static_cast<double>(allocations), "", NAN, NAN});
  std::printf("bench_loop: 4 arms at %.0f Hz, %d sim sub-steps per period (gravity compensation + hold)\n",
              settings.rate_hz, sim_config.substeps);
  bench::print_figures(figures);
  if (!bench::write_figures(out_dir + "/loop.json", figures)) return 1;
  if (allocations != 0) {
    std::fprintf(stderr, "bench_loop: %llu allocations in the loop\n", static_cast<unsigned long long>(allocations));
    return 1;
  }
  return 0;
}
