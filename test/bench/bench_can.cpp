// SocketCAN backend benchmark: what one control period of a PSM costs the backend at the rate of
// config/hil_can.json, over a socketpair carrying struct can_frame (this host's kernel has no
// CAN). Only PSM1 (7 drives), its trocar sensor and the console IO node are on the bus; the drive
// emulator answers in its own thread, stepping the simulated PSM.
//
//   bench_can [--out-dir DIR] [--batches N]
//
// Figures (medians over batches of 200 periods):
//   codec_per_tick         encode the 7 targets and SYNC, decode 7 feedback PDOs, IO and trocar:
//                          the protocol arithmetic alone, no system call
//   write_per_tick         write(): targets encoded and sent in one sendmmsg
//   read_per_tick          read(): drain, SYNC, wait for and decode the 9 answers; includes the
//                          far side's reply (its simulation step is the next figure)
//   emulator_step          the emulator's own simulation step per SYNC, for the subtraction
// each against the period (ratio = share of the period). Writes DIR/can.json. Exit status 1 if a
// timed period allocates.
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "app/config_file.h"
#include "app/run_config.h"
#include "hal/socketcan/can_scaling.h"
#include "hal/socketcan/socketcan_backend.h"
#include "sim_hal/can_emulator/drive_emulator.h"
#include "sim_hal/sim_backend.h"
#include "test/bench/bench_report.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::can;


int main(int argc, char** argv) {
  const std::string out_dir = bench::out_dir_from_args(argc, argv);
  int batches = 31;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--batches") batches = std::atoi(argv[i + 1]);
  }
  static RunConfig config;
  ConfigErrors errors;
  if (!load_config(SUTURE_SOURCE_DIR "/config/hil_can.json", &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  for (int a : {HAL_ARM_MTMR, HAL_ARM_MTML, HAL_ARM_PSM2}) config.arms[a].present = false;
  std::strcpy(config.hal.socketcan.io_interface, config.hal.socketcan.arms[HAL_ARM_PSM1].interface);
  config.sim.world = false;
  static CanBackendConfig can;
  std::string error;
  if (!can_backend_config_from(config, &can, &error)) {
    std::fprintf(stderr, "bench_can: %s\n", error.c_str());
    return 1;
  }
  can.clock = CanClockSource::kSync;  // the far side paces; the figures are CPU and system-call cost
  can.sync_read_timeout_ms = 1000;
  const double period_ns = 1e9 / can.rate_hz;

  sim::SimBackendConfig sc = sim::sim_backend_config_from(config);
  hal_error hal_err{};
  sim::SimBackend* const sim_backend = sim::SimBackend::create(sc, &hal_err);
  if (!sim_backend) {
    std::fprintf(stderr, "bench_can: %s\n", hal_err.message);
    return 1;
  }
  static sim::DriveEmulator emulator;
  if (!emulator.init(can, sim_backend, nullptr, &error)) {
    std::fprintf(stderr, "bench_can: %s\n", error.c_str());
    return 1;
  }
  int sv[2];
  if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv) != 0) return 1;
  std::atomic<bool> stop{false};
  std::thread far_side([&] { emulator.run(&sv[1], &stop, 0); });
  CanBackend* backend = can_backend_create(can, &sv[0], nullptr, &hal_err);
  if (!backend) {
    std::fprintf(stderr, "bench_can: %s\n", hal_err.message);
    stop.store(true, std::memory_order_release);
    far_side.join();
    return 1;
  }

  hal_input_frame in{};
  hal_output_frame out{};
  out.arm[HAL_ARM_PSM1].mode = HAL_MODE_POSITION;
  out.arm[HAL_ARM_PSM1].amplifier_enable = 1;
  can_backend_read(backend, &in);
  for (int i = 0; i < 7; ++i) out.arm[HAL_ARM_PSM1].position[i] = in.arm[HAL_ARM_PSM1].position[i];
  for (int k = 0; k < 20; ++k) {  // enable sequence and warm-up
    can_backend_write(backend, &out);
    can_backend_read(backend, &in);
  }

  constexpr int kPerBatch = 200;
  std::vector<double> read_ns, write_ns, codec_ns;
  uint64_t allocations = 0;
  const CanArmSetup& arm = can.arms[HAL_ARM_PSM1];
  can_frame frames[16];
  for (int b = 0; b < batches; ++b) {
    double r = 0.0, w = 0.0;
    const test_support::AllocationScope scope;
    for (int k = 0; k < kPerBatch; ++k) {
      for (int i = 0; i < 7; ++i) out.arm[HAL_ARM_PSM1].position[i] = in.arm[HAL_ARM_PSM1].position[i] + 1e-5;
      const double t0 = bench::now_ns();
      can_backend_write(backend, &out);
      const double t1 = bench::now_ns();
      can_backend_read(backend, &in);
      const double t2 = bench::now_ns();
      w += t1 - t0;
      r += t2 - t1;
    }
    allocations += scope.allocations();
    read_ns.push_back(r / kPerBatch);
    write_ns.push_back(w / kPerBatch);
    // The codec alone, on the same values.
    volatile double sink = 0.0;
    const double c0 = bench::now_ns();
    for (int k = 0; k < kPerBatch; ++k) {
      for (int i = 0; i < 7; ++i) {
        frames[i] = target_position_frame(arm.first_node + i, counts_from_position(out.arm[HAL_ARM_PSM1].position[i],
                                                                                    arm.counts_per_unit[i]));
      }
      frames[7] = sync_frame();
      for (int i = 0; i < 7; ++i) {
        AxisFeedback fb;
        fb.position = counts_from_position(in.arm[HAL_ARM_PSM1].position[i], arm.counts_per_unit[i]) + k;
        const can_frame f = axis_feedback_frame(arm.first_node + i, fb);
        AxisFeedback back;
        decode_axis_feedback(f, &back);
        sink = sink + position_from_counts(back.position, arm.counts_per_unit[i]) +
               velocity_from_raw(back.velocity, arm.velocity_lsb[i]) +
               effort_from_current(back.current, arm.current_lsb_A, arm.torque_per_amp[i]);
      }
      uint8_t bits = 0;
      decode_u8(io_frame(can.io_node, static_cast<uint8_t>(k)), &bits);
      int16_t fx = 0, fy = 0;
      decode_trocar(trocar_frame(can.trocar_node[0], static_cast<int16_t>(k), 0), &fx, &fy);
      sink = sink + bits + fx + fy + frames[k % 8].data[0];
    }
    codec_ns.push_back((bench::now_ns() - c0) / kPerBatch);
  }
  const CanBackendStats stats = can_backend_stats(backend);
  can_backend_destroy(backend);
  stop.store(true, std::memory_order_release);
  far_side.join();
  close(sv[0]);
  close(sv[1]);

  // The emulator's step alone: the simulated PSM's period.
  std::vector<double> step_ns;
  hal_input_frame sample{};
  hal_output_frame command{};
  command.arm[HAL_ARM_PSM1] = out.arm[HAL_ARM_PSM1];
  for (int b = 0; b < batches; ++b) {
    const double t0 = bench::now_ns();
    for (int k = 0; k < kPerBatch; ++k) {
      sim_backend->write(&command);
      sim_backend->sleep_until(sim_backend->now_ns() + static_cast<int64_t>(period_ns));
      sim_backend->read(&sample);
    }
    step_ns.push_back((bench::now_ns() - t0) / kPerBatch);
  }
  delete sim_backend;

  auto figure = [&](const char* name, const std::vector<double>& v) {
    bench::Figure f;
    f.name = name;
    f.unit = "us";
    f.value = bench::median(v) * 1e-3;
    f.reference = "period";
    f.reference_value = period_ns * 1e-3;
    f.ratio = f.value / f.reference_value;
    return f;
  };
  std::vector<bench::Figure> figures = {figure("codec_per_tick", codec_ns), figure("write_per_tick", write_ns),
                                        figure("read_per_tick", read_ns), figure("emulator_step", step_ns)};
  bench::Figure calls;
  calls.name = "send_calls_per_tick";
  calls.unit = "calls";
  calls.value = static_cast<double>(stats.send_calls) / static_cast<double>(stats.syncs);
  figures.push_back(calls);
  std::printf("bench_can: PSM1 alone on one bus at %.0f Hz (7 drives, IO node, trocar sensor), %d batches of %d periods\n",
              can.rate_hz, batches, kPerBatch);
  bench::print_figures(figures);
  if (!bench::write_figures(out_dir + "/can.json", figures)) return 1;
  if (allocations != 0 && test_support::allocation_counting_active()) {
    std::fprintf(stderr, "bench_can: %llu allocations in timed periods\n", static_cast<unsigned long long>(allocations));
    return 1;
  }
  return 0;
}
