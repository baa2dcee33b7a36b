// What the telemetry publishes (msgs/telemetry.h): every present arm at the decimation, from the
// deferred worker's thread, chained after the controller in the loop; the assist's messages.
#include <gtest/gtest.h>

#include "test/unit/test_lcm_messages_support.h"

using namespace suture;
using namespace suture::msgs;
using namespace lcm_message_test;

// ---------------------------------------------------------------- telemetry and assist content

TEST_F(LcmTest, TelemetryPublishesEveryPresentArmAtTheDecimation) {
  Telemetry telemetry;
  TelemetrySettings settings;
  settings.decimation = 5;
  settings.rate_hz = 500.0;
  std::string error;
  ASSERT_TRUE(telemetry.open(bus, settings, &error)) << error;
  Subscriber<suture_msgs_joint_state_t> js[HAL_ARM_COUNT];
  Inbox<suture_msgs_joint_state_t> inbox[HAL_ARM_COUNT];
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    SubscriberSettings s;
    s.expected_arm = a;
    ASSERT_TRUE(js[a].subscribe(bus, channel::measured_js(a), s, &Inbox<suture_msgs_joint_state_t>::on, &inbox[a]));
  }
  Subscriber<suture_msgs_loop_stats_t> stats_sub;
  Inbox<suture_msgs_loop_stats_t> stats_inbox;
  ASSERT_TRUE(stats_sub.subscribe(bus, channel::kLoopStats, SubscriberSettings{}, &Inbox<suture_msgs_loop_stats_t>::on,
                                  &stats_inbox));
  LoopStatistics stats;
  const hal_output_frame out{};
  for (uint64_t t = 0; t < 23; ++t) {
    hal_input_frame in = test_frame(t);
    in.arm[HAL_ARM_MTML].present = 0;  // absent arms are not published
    in.arm[HAL_ARM_PSM1].axis_status[2] = HAL_AXIS_STALE;
    stats.ticks = t + 1;
    stats.overruns = t / 10;
    stats.worst_tick_ns = 1000 + static_cast<int64_t>(t);
    stats.wall_overruns = t / 4;
    stats.worst_wall_lateness_ns = 500 + static_cast<int64_t>(t);
    stats.windows = t / 7;
    stats.period = IntervalStatistics{666666.5 + t, 1234.25, 600000 + static_cast<int64_t>(t), 700000, 1500};
    stats.compute = IntervalStatistics{200000.0 + t, 99.5, 150000, 250000 + static_cast<int64_t>(t), 1500};
    telemetry.on_tick(in, out, stats, t == 20 ? static_cast<uint32_t>(LoopFault::kOverruns) : 0u);
    bus.handle_pending();
  }
  EXPECT_EQ(telemetry.ticks(), 23u);
  EXPECT_EQ(telemetry.snapshots(), 5u);  // ticks 0, 5, 10, 15, 20
  EXPECT_TRUE(inbox[HAL_ARM_MTML].got.empty());
  ASSERT_EQ(inbox[HAL_ARM_PSM1].got.size(), 5u);
  const suture_msgs_joint_state_t& last = inbox[HAL_ARM_PSM1].got.back();
  const hal_input_frame expect = test_frame(20);
  EXPECT_EQ(last.sequence, 4);
  EXPECT_EQ(last.hal_sequence, 20);
  EXPECT_EQ(last.hal_time_ns, expect.timestamp_ns);
  EXPECT_EQ(last.count, 7);
  EXPECT_EQ(last.position[6], expect.arm[HAL_ARM_PSM1].position[6]);
  EXPECT_EQ(last.position[7], 0.0);  // past count
  EXPECT_EQ(last.velocity[3], expect.arm[HAL_ARM_PSM1].velocity[3]);
  EXPECT_EQ(last.axis_status[2], HAL_AXIS_STALE);
  EXPECT_EQ(inbox[HAL_ARM_MTMR].got.back().count, 8);
  ASSERT_EQ(stats_inbox.got.size(), 5u);
  EXPECT_EQ(stats_inbox.got.back().ticks, 21);
  EXPECT_EQ(stats_inbox.got.back().overruns, 2);
  EXPECT_EQ(stats_inbox.got.back().worst_tick_ns, 1020);
  EXPECT_EQ(stats_inbox.got.back().wall_overruns, 5);
  EXPECT_EQ(stats_inbox.got.back().worst_wall_lateness_ns, 520);
  // The period statistics of tick 20 (the dVRK's mean, sd, min, max of period and compute time).
  EXPECT_EQ(stats_inbox.got.back().stats_windows, 2);
  EXPECT_EQ(stats_inbox.got.back().stats_window_samples, 1500);
  EXPECT_EQ(stats_inbox.got.back().period_mean_ns, 666686.5);
  EXPECT_EQ(stats_inbox.got.back().period_sd_ns, 1234.25);
  EXPECT_EQ(stats_inbox.got.back().period_min_ns, 600020);
  EXPECT_EQ(stats_inbox.got.back().period_max_ns, 700000);
  EXPECT_EQ(stats_inbox.got.back().compute_mean_ns, 200020.0);
  EXPECT_EQ(stats_inbox.got.back().compute_sd_ns, 99.5);
  EXPECT_EQ(stats_inbox.got.back().compute_min_ns, 150000);
  EXPECT_EQ(stats_inbox.got.back().compute_max_ns, 250020);
  EXPECT_EQ(stats_inbox.got.back().rate_hz, 500.0);
  EXPECT_EQ(stats_inbox.got.back().faults, static_cast<int32_t>(LoopFault::kOverruns));
  for (int a = 0; a < HAL_ARM_COUNT; ++a) EXPECT_EQ(js[a].counters().rejected, 0u);
}

TEST_F(LcmTest, DeferredTelemetryWorkerPublishesFromItsOwnThread) {
  Telemetry telemetry;
  TelemetrySettings settings;
  settings.decimation = 1;
  settings.deferred = true;
  settings.queue_depth = 256;
  settings.joint_states = false;
  std::string error;
  ASSERT_TRUE(telemetry.open(bus, settings, &error)) << error;
  ASSERT_TRUE(telemetry.start_worker(1));
  LoopStatistics stats;
  const hal_output_frame out{};
  for (uint64_t t = 0; t < 100; ++t) telemetry.on_tick(test_frame(t), out, stats, 0);
  telemetry.stop_worker();  // drains what is left
  EXPECT_EQ(telemetry.loop_stats_publisher().published(), 100u);
  EXPECT_EQ(telemetry.dropped(), 0u);
}

TEST_F(LcmTest, LoopWithTelemetryChainsTheControllerAndTheHook) {
  Telemetry telemetry;
  TelemetrySettings settings;
  settings.decimation = 1;
  ASSERT_TRUE(telemetry.open(bus, settings, nullptr));
  struct Counter {
    int calls = 0;
    static bool tick(void* c, const hal_input_frame&, hal_output_frame&) { return ++static_cast<Counter*>(c)->calls > 0; }
  } counter;
  LoopWithTelemetry chain;
  chain.controller_context = &counter;
  chain.controller = &Counter::tick;
  chain.telemetry = &telemetry;
  const LoopCallbacks cb = chain.loop_callbacks();
  hal_input_frame in = test_frame(1);
  hal_output_frame out{};
  EXPECT_TRUE(cb.controller(cb.context, in, out));
  cb.telemetry(cb.context, in, out, LoopStatistics{}, 0);
  EXPECT_EQ(counter.calls, 1);
  EXPECT_EQ(telemetry.loop_stats_publisher().published(), 1u);
}

TEST_F(LcmTest, AssistHelpersPublishValidMessages) {
  AssistPublisher assist;
  std::string error;
  ASSERT_TRUE(assist.open(bus, &error)) << error;
  Subscriber<suture_msgs_assist_status_t> status;
  Subscriber<suture_msgs_stitch_t> stitch;
  Subscriber<suture_msgs_stitch_metrics_t> metrics;
  Subscriber<suture_msgs_fault_t> faults;
  ASSERT_TRUE(status.subscribe(bus, channel::kAssistStatus, SubscriberSettings{}, nullptr, nullptr));
  ASSERT_TRUE(stitch.subscribe(bus, channel::kAssistStitch, SubscriberSettings{}, nullptr, nullptr));
  ASSERT_TRUE(metrics.subscribe(bus, channel::kAssistMetrics, SubscriberSettings{}, nullptr, nullptr));
  ASSERT_TRUE(faults.subscribe(bus, channel::kFaults, SubscriberSettings{}, nullptr, nullptr));

  Pose frame;
  frame.R = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  frame.p = Vec3(0.01, -0.02, 0.03);

  AssistStatusReport s;
  s.fsm_state = FsmState::kSelectionArmed;
  s.paradigm = static_cast<uint8_t>(ParadigmKind::kSupervised);
  std::strcpy(s.password, "RRL");
  s.sigma = 0.5;
  s.stiffness = 120.0;
  s.instruction_id = static_cast<int>(FsmState::kSelectionArmed);
  ASSERT_TRUE(assist.publish_status(s));  // without a stitch: identity frame
  s.has_stitch = true;
  s.stitch_frame = frame;
  ASSERT_TRUE(assist.publish_status(s));

  StitchReport st;
  st.index = 1;
  st.insertion_point = Vec3(0.005, 0, 0);
  st.extraction_point = Vec3(-0.005, 0, 0);
  st.frame = frame;
  st.radius = 0.00875;
  st.base_angle = 1.2;
  ASSERT_TRUE(assist.publish_stitch(st));

  MetricsReport mr;
  mr.stitch_index = 1;
  mr.phase = 1;
  mr.paradigm = static_cast<uint8_t>(ParadigmKind::kSharedMapping);
  mr.metrics.time_s = 9.0;
  mr.metrics.fnt_mean_N = 0.4;
  mr.metrics.fnt_max_N = 1.1;
  mr.metrics.samples = 900;
  mr.metrics.success = true;
  ASSERT_TRUE(assist.publish_metrics(mr));

  FaultReport fr;
  fr.code = HAL_FAULT_WATCHDOG;
  fr.arm = HAL_ARM_PSM2;
  fr.text = "watchdog expired";
  ASSERT_TRUE(assist.publish_fault(fr));

  EXPECT_EQ(bus.handle_pending(), 5);
  EXPECT_EQ(status.counters().accepted, 2u);
  EXPECT_EQ(stitch.counters().accepted, 1u);
  EXPECT_EQ(metrics.counters().accepted, 1u);
  EXPECT_EQ(faults.counters().accepted, 1u);

  const auto& a = status.latest();
  EXPECT_EQ(a.fsm_state, static_cast<int8_t>(FsmState::kSelectionArmed));
  EXPECT_EQ(a.password_length, 3);
  EXPECT_EQ(a.password[2], 'L');
  EXPECT_EQ(a.password[3], 0);
  EXPECT_EQ(a.has_stitch, 1);
  const Pose back = pose_from_fields(a.stitch_position, a.stitch_orientation);
  EXPECT_LT((back.R - frame.R).norm(), 1e-12);
  EXPECT_LT((back.p - frame.p).norm(), 1e-15);
  EXPECT_EQ(stitch.latest().radius, 0.00875);
  EXPECT_EQ(metrics.latest().samples, 900);
  EXPECT_EQ(metrics.latest().success, 1);
  EXPECT_EQ(faults.latest().arm, HAL_ARM_PSM2);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(faults.latest().text), faults.latest().text_length), "watchdog expired");
}
