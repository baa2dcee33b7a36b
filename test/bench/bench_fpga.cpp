// FPGA backend benchmark: what the "fpga" backend costs the control tick with the four arms of
// config/default.json on their eight boards: read (the seqlock snapshot of every board, counts to
// joint positions, velocities and efforts through the coupling, the safety checks) and write (the
// joint servo with gravity for the PSMs, efforts for the MTMs, torques to DAC counts, the post and
// the kicks). The emulator (lockstep, driven from this thread between ticks, outside the timing)
// refreshes the window every tick, so every read copies fresh registers.
//
//   bench_fpga [--out-dir DIR] [--ticks N]
//
// Figures (medians and 99th percentiles of single calls, ns): read against the bare seqlock copy
// of the same registers (what any reader of the window pays), write against the bare stores of
// the same registers, and read + write against the control period (the share of the 1 ms tick).
// Writes DIR/fpga.json. Exit status 1 if a timed call allocates or the backend reports a fault.
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "app/run_config.h"
#include "core/model/dynamics.h"
#include "core/robot/arm_set.h"
#include "hal/fpga/fpga_backend.h"
#include "hal/fpga/fpga_registers.h"
#include "sim_hal/fpga_emulator/fpga_emulator.h"
#include "test/bench/bench_report.h"
#include "test/bench/bench_setup.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::fpga;

namespace {

// The registers a read copies, with the same protocol, into a sink the compiler must keep.
__attribute__((noinline)) uint32_t bare_copy(const volatile uint8_t* w, const int* boards, int count, uint32_t* sink) {
  uint32_t before;
  do {
    before = load_acquire(w, kRegSnapshotSeq);
    uint32_t* out = sink;
    *out++ = load(w, kRegClockLo);
    *out++ = load(w, kRegClockHi);
    for (int k = 0; k < count; ++k) {
      const uint32_t base = board_offset(boards[k]);
      for (uint32_t offset = 0; offset < 0x68; offset += 4) *out++ = load(w, base + offset);
    }
    fence_acquire();
  } while ((before & 1u) || load(w, kRegSnapshotSeq) != before);
  return sink[0];
}

__attribute__((noinline)) void bare_post(volatile uint8_t* w, const int* boards, int count, uint32_t value) {
  for (int k = 0; k < count; ++k) {
    const uint32_t base = board_offset(boards[k]);
    for (int s = 0; s < kAxesPerBoard; ++s) store(w, base + current_command_register(s), kCurrentZero + (value & 7u));
    store(w, base + kRegControl, 0);
  }
  fence_release();
  for (int k = 0; k < count; ++k) store(w, board_offset(boards[k]) + kRegWatchdogKick, value);
}

}  // namespace

int main(int argc, char** argv) {
  int ticks = 20000;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--ticks") ticks = std::atoi(argv[i + 1]);
  }
  const std::string out_dir = bench::out_dir_from_args(argc, argv);
  RunConfig config;
  ArmSet arms;
  if (!bench::load_shipped_arms(config, arms, "bench_fpga")) return 1;
  struct stat st;
  const std::string dir = stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode) ? "/dev/shm" : "/tmp";
  const std::string window = dir + "/suture-bench-fpga-" + std::to_string(getpid());
  std::snprintf(config.hal.fpga.device, sizeof config.hal.fpga.device, "%s", window.c_str());
  config.hal.fpga.clock = FpgaClock::kBoard;
  config.sim.world = false;

  sim::FpgaEmulatorSetup setup = sim::fpga_emulator_setup_from(config);
  setup.lockstep = true;
  setup.unlink_on_close = true;
  std::string error;
  std::unique_ptr<sim::FpgaEmulator> emulator(sim::FpgaEmulator::create(setup, &error));
  if (!emulator) {
    std::fprintf(stderr, "bench_fpga: %s\n", error.c_str());
    return 1;
  }
  FpgaBackendConfig backend_config = fpga_backend_config_from(config);
  hal_backend* handle = nullptr;
  hal_error hal_err{};
  if (fpga_hal_methods.open(&backend_config, &handle, &hal_err) != 0) {
    std::fprintf(stderr, "bench_fpga: %s\n", hal_err.message);
    return 1;
  }
  const FpgaBackend& backend = *fpga_backend(handle);

  // Masters: their gravity torques at the start pose, as efforts; slaves: hold a position set
  // point through the backend's servo (with its gravity feed-forward).
  hal_input_frame in;
  hal_output_frame out;
  std::memset(&out, 0, sizeof out);
  fpga_hal_methods.read(handle, &in);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    hal_arm_output& cmd = out.arm[a];
    cmd.amplifier_enable = 1;
    const int n = arms.model[a].dof;
    JointVector q(n), g(n);
    for (int i = 0; i < n; ++i) q[i] = in.arm[a].position[i];
    gravity_torques(arms.model[a], arms.workspace[a], q, g);
    cmd.mode = a < 2 ? HAL_MODE_EFFORT : HAL_MODE_POSITION;
    for (int i = 0; i < n; ++i) {
      cmd.effort[i] = g[i];
      cmd.position[i] = q[i];
    }
  }

  int boards[kMaxBoards];
  int board_count = 0;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    for (int b = 0; b < backend.arms().map[a].board_count; ++b) boards[board_count++] = backend.arms().map[a].board[b];
  }
  volatile uint8_t* w = backend.window().base;
  static uint32_t sink[2 + kMaxBoards * 26];

  std::vector<double> read_ns, write_ns, tick_ns, copy_ns, post_ns;
  read_ns.reserve(ticks);
  write_ns.reserve(ticks);
  tick_ns.reserve(ticks);
  copy_ns.reserve(ticks);
  post_ns.reserve(ticks);
  uint64_t allocations = 0;
  for (int k = 0; k < ticks; ++k) {
    const test_support::AllocationScope scope;
    const double t0 = bench::now_ns();
    fpga_hal_methods.read(handle, &in);
    const double t1 = bench::now_ns();
    out.sequence = in.sequence;
    fpga_hal_methods.write(handle, &out);
    const double t2 = bench::now_ns();
    allocations += scope.allocations();
    read_ns.push_back(t1 - t0);
    write_ns.push_back(t2 - t1);
    tick_ns.push_back(t2 - t0);
    if (!emulator->try_lockstep_cycle()) {
      std::fprintf(stderr, "bench_fpga: the emulator saw no complete post at tick %d\n", k);
      return 1;
    }
    // The bare protocol on the same, freshly published registers (its post is not committed: it
    // reuses the backend's kick value, so the emulator's next cycle sees the backend's own).
    const double t3 = bench::now_ns();
    bare_copy(w, boards, board_count, sink);
    const double t4 = bench::now_ns();
    copy_ns.push_back(t4 - t3);
  }
  // The bare post last: it changes the kicks, which the emulator would then commit.
  for (int k = 0; k < ticks; ++k) {
    const double t0 = bench::now_ns();
    bare_post(w, boards, board_count, static_cast<uint32_t>(k) | 0x80000000u);
    post_ns.push_back(bench::now_ns() - t0);
  }
  fpga_hal_methods.close(handle);
  hal_fault_report report;
  fpga_hal_methods.faults(handle, &report);

  const double period_ns = 1e9 / config.loop.rate_hz;
  std::vector<bench::Figure> figures;
  auto add = [&](const char* name, double value, const char* reference, double reference_value) {
    bench::Figure f;
    f.name = name;
    f.unit = "ns";
    f.value = value;
    f.reference = reference ? reference : "";
    f.reference_value = reference ? reference_value : NAN;
    f.ratio = reference ? value / reference_value : NAN;
    figures.push_back(f);
  };
  const double copy = bench::median(copy_ns), post = bench::median(post_ns);
  add("fpga read median (4 arms)", bench::median(read_ns), "bare copy", copy);
  add("fpga read p99", bench::percentile(read_ns, 99), "bare copy", copy);
  add("fpga write median (4 arms)", bench::median(write_ns), "bare post", post);
  add("fpga write p99", bench::percentile(write_ns, 99), "bare post", post);
  add("fpga read+write median", bench::median(tick_ns), "period", period_ns);
  add("fpga read+write p99", bench::percentile(tick_ns, 99), "period", period_ns);
  add("bare copy median (8 boards)", copy, nullptr, 0);
  add("bare post median (8 boards)", post, nullptr, 0);
  bench::print_figures(figures);
  std::printf("%d ticks, %d boards, %llu allocations in the timed calls, faults latched 0x%x\n", ticks, board_count,
              static_cast<unsigned long long>(allocations), report.latched);
  if (!bench::write_figures(out_dir + "/fpga.json", figures)) return 1;
  if (test_support::allocation_counting_active() && allocations != 0) return 1;
  if (report.latched != 0) {
    std::fprintf(stderr, "bench_fpga: the backend reported: %s\n", report.last_message);
    return 1;
  }
  return 0;
}
