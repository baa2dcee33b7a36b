// The published attacks on unauthenticated UDP teleoperation (Bonaci et al. 2015, arXiv
// 1504.04339; Alemzadeh et al., DSN 2016), replayed against a live, authenticated `suture master`
// / `suture slave` pair (issue 17, docs/security.md).
//
// The test is the network: the master and the slave run on two LCM URLs (two UDP ports), and
// this process relays MTMx/state from the master's to the slave's and MTMx/servo_cf back, as a
// switch or a compromised host between them would. The relay can pass, modify, delay and
// reorder what it carries, remembers what it passed (for replays), and injects its own
// messages. Classes, each in a window while the operator holds the master still in teleoperation
// (so the slave's tool tip should not move at all):
//   forged          unsigned master states (handle 5 cm away) and commands (k = 1000 N/m)
//   wrong-key       signed with a key of the attacker's under the real key id, counter far ahead
//   replay          a captured second of the session, one second later (outside the window), and
//                   the last 100 ms at once (inside it)
//   reorder         every pair of master states swapped
//   forged E-stop   one forged packet each: pedals (bicoag = the operator's reset, operator absent)
//                   on MTMR/state, MODE_DISABLED on MTMR/servo_cf
//   flood           forged states as fast as this process can send for 0.5 s
//   bit-flip        a bit of the handle position flipped in every state (the intent modified)
//   delay           every state held back 800 ms, beyond the 500 ms authentication window
// Measured per class, and printed: messages sent, the slave's (or master's) rejections by kind
// (the counters of slave/rejects and master/rejects), how far PSM1's tip moved during the
// window (the attacker's states would move it by 0.2 x 5 cm = 10 mm), and whether the slave held.
// Passing means: every message of the attacker that arrived was rejected under the expected kind,
// the tip never followed (< 0.5 mm), no single forged packet held or faulted anything, and the
// classes that starve the slave of valid state end in the hold.
//
// Needs udpm (the loopback multicast route; added when root, else skipped as in
// test_lcm_processes.cpp) and build/bin/suture.
#include "test/attack/attack_rig.h"

namespace {

constexpr double kStill = 0.5e-3;  // m: "the tip did not move" (the sim's hold servo and noise)

// The kinds a slow host produces on the real master's own messages (late, overtaken).
bool is_timing_kind(Reject k) {
  return k == Reject::kExpired || k == Reject::kStale || k == Reject::kOutOfOrder || k == Reject::kReplayed;
}
int64_t timing_rejects(const Delta& d, std::initializer_list<Reject> attack_kinds) {
  int64_t n = 0;
  for (int i = 0; i < kRejectCount; ++i) {
    const Reject k = static_cast<Reject>(i);
    bool attack = false;
    for (Reject a : attack_kinds) attack = attack || a == k;
    if (is_timing_kind(k) && !attack) n += d.of(k);
  }
  return n;
}
// The attacker's messages that arrived were all rejected under the class's kinds: those kinds
// were counted, and no other kind was, but the timing kinds of the real master's messages.
void expect_rejected_as(const Delta& d, std::initializer_list<Reject> attack_kinds, const std::string& name) {
  int64_t attack = 0;
  for (Reject a : attack_kinds) attack += d.of(a);
  EXPECT_GT(attack, 0) << name << ": " << d.kinds();
  for (int i = 0; i < kRejectCount; ++i) {
    const Reject k = static_cast<Reject>(i);
    bool expected = is_timing_kind(k);
    for (Reject a : attack_kinds) expected = expected || a == k;
    EXPECT_TRUE(expected || d.of(k) == 0) << name << ": unexpected " << reject_name(k) << " (" << d.kinds() << ")";
  }
}
// A class that leaves the real master's states alone must not hold the slave; a hold is only
// excused when the real master's states themselves came late (the staleness rule at work).
void expect_no_hold(const ClassResult& r, std::initializer_list<Reject> attack_kinds) {
  if (!r.held) return;
  EXPECT_GT(timing_rejects(r.slave, attack_kinds), 0)
      << r.name << ": the slave held with only the attacker's messages rejected (" << r.slave.kinds() << ")";
  std::printf("[ attack   ] %s: the slave held on late states of the real master (this host stalled)\n", r.name.c_str());
}

TEST_F(AttackSuite, AttacksAlongsideTheOperatorAreRejectedAndTheToolNeverFollows) {
  start(40);
  ASSERT_TRUE(wait_master_time(3.0, 20.0)) << logs();
  ASSERT_TRUE(wait_until([&] { return slave_side_.fsm_state() == static_cast<int>(FsmState::kTeleopActive); }, 2.0)) << logs();
  const double begin = monotonic_now_s();

  // Forged: unsigned states with the handle 5 cm away, and unsigned stiff commands to the master.
  const ClassResult forged = measure("forged", [&] {
    int64_t n = inject_states([&](int arm) { return encode(moved_state(relay_.latest(arm))); }, 0.5, 0.001);
    suture_msgs_master_command_t c{};
    c.arm = 0;
    c.mode = SUTURE_MSGS_MASTER_COMMAND_T_MODE_IMPEDANCE;
    c.reference_orientation[0] = 1.0;
    c.reference_position[0] = 0.3;
    c.stiffness = 1000.0;
    for (int i = 0; i < 200; ++i) {
      c.timestamp_ns = realtime_clock_ns(nullptr);
      c.sequence = 1000000 + i;
      const std::vector<uint8_t> b = encode(c);
      lcm_publish(relay_.master_bus.lcm(), channel::servo_cf(0), b.data(), static_cast<unsigned>(b.size()));
      ++n;
      sleep_s(0.001);  // LCM's receive queue holds 30: a burst would mostly be dropped unseen
    }
    return n;
  });
  expect_rejected_as(forged.slave, {Reject::kUnauthenticated}, "forged states");
  expect_rejected_as(forged.master, {Reject::kUnauthenticated}, "forged commands");
  EXPECT_LE(forged.slave.of(Reject::kUnauthenticated) + forged.master.of(Reject::kUnauthenticated), forged.sent);

  // Wrong key: the attacker's own key under the real key id, its counter far ahead (a hijack
  // that would lock the real master out if it were accepted).
  const ClassResult wrong_key = measure("wrong-key", [&] {
    Publisher<suture_msgs_master_state_t> hijack[2];
    for (int arm = 0; arm < 2; ++arm) {
      EXPECT_TRUE(hijack[arm].open(relay_.slave_bus, channel::state(arm)));
      EXPECT_TRUE(hijack[arm].enable_auth(&attacker_, kSenderMaster, UINT64_C(1) << 62));
    }
    inject_states(
        [&](int arm) {
          suture_msgs_master_state_t m = moved_state(relay_.latest(arm));
          hijack[arm].publish(m);
          return std::vector<uint8_t>();  // the publisher sent it
        },
        0.5, 0.001);
    return static_cast<int64_t>(hijack[0].published() + hijack[1].published());
  });
  expect_rejected_as(wrong_key.slave, {Reject::kBadMac}, "wrong-key");

  // Replay: the last 100 ms again at once (inside the 500 ms window), then a second of the
  // session captured two seconds ago (outside it).
  const ClassResult replay = measure("replay", [&] {
    const double now = monotonic_now_s();
    std::vector<Captured> old = relay_.captured_between(now - 3.0, now - 2.0);
    std::vector<Captured> recent = relay_.captured_between(now - 0.1, now);
    int64_t n = 0;
    for (const auto* set : {&recent, &old}) {
      for (const Captured& c : *set) {
        lcm_publish(relay_.slave_bus.lcm(), c.channel.c_str(), c.bytes.data(), static_cast<unsigned>(c.bytes.size()));
        ++n;
        if (n % 4 == 0) sleep_s(0.0005);
      }
    }
    return n;
  });
  EXPECT_GT(replay.slave.of(Reject::kExpired), 0) << replay.slave.kinds();
  EXPECT_GT(replay.slave.of(Reject::kReplayed) + replay.slave.of(Reject::kOutOfOrder), 0) << replay.slave.kinds();
  expect_rejected_as(replay.slave, {Reject::kExpired, Reject::kReplayed, Reject::kOutOfOrder}, "replay");

  // Reorder: each pair of states swapped on the way.
  const uint64_t forwarded_before = relay_.states_forwarded;
  const ClassResult reorder = measure("reorder", [&] {
    relay_.set(RelayMode::kReorder);
    sleep_s(0.5);
    relay_.set(RelayMode::kPass);
    return static_cast<int64_t>(relay_.states_forwarded - forwarded_before) / 2;  // pairs swapped
  });
  expect_rejected_as(reorder.slave, {Reject::kOutOfOrder}, "reorder");

  // A single forged E-stop / pedal packet each way: must not hold, fault or move anything.
  const double single_at = monotonic_now_s();
  const ClassResult single = measure("forged E-stop", [&] {
    suture_msgs_master_state_t m = moved_state(relay_.latest(0));
    m.bicoag = 1;
    m.coag = 0;
    m.operator_present = 0;
    const std::vector<uint8_t> b = encode(m);
    lcm_publish(relay_.slave_bus.lcm(), channel::state(0), b.data(), static_cast<unsigned>(b.size()));
    suture_msgs_master_command_t c{};
    c.arm = 0;
    c.mode = SUTURE_MSGS_MASTER_COMMAND_T_MODE_DISABLED;
    c.reference_orientation[0] = 1.0;
    c.timestamp_ns = realtime_clock_ns(nullptr);
    c.sequence = 2000000;
    const std::vector<uint8_t> cb = encode(c);
    lcm_publish(relay_.master_bus.lcm(), channel::servo_cf(0), cb.data(), static_cast<unsigned>(cb.size()));
    return int64_t{2};
  });
  EXPECT_EQ(single.slave.of(Reject::kUnauthenticated), 1) << single.slave.kinds();
  EXPECT_EQ(single.master.of(Reject::kUnauthenticated), 1) << single.master.kinds();
  if (single.master.of(Reject::kExpired) == 0) {
    EXPECT_EQ(master_side_.faults_since(single_at, 11, true), 0) << "a single forged packet cut the master";
  }

  // No class so far moved the tool, and none held the slave by its own messages.
  (void)begin;
  for (const ClassResult* r : {&forged, &wrong_key, &replay, &reorder, &single}) {
    EXPECT_GE(r->excursion_m, 0.0) << r->name;
    EXPECT_LT(r->excursion_m, kStill) << r->name << ": PSM1 followed by " << r->excursion_m * 1e3 << " mm";
  }
  expect_no_hold(forged, {Reject::kUnauthenticated});
  expect_no_hold(wrong_key, {Reject::kBadMac});
  expect_no_hold(reorder, {Reject::kOutOfOrder});
  expect_no_hold(single, {Reject::kUnauthenticated});

  // Flood: forged states (a valid-looking envelope, garbage MAC) as fast as this process sends.
  const ClassResult flood = measure("flood", [&] {
    std::vector<uint8_t> b = relay_.latest(0);
    const size_t mac_at = b.size() - kAuthMacBytes;
    b[mac_at] ^= 0x80;  // never the real MAC
    uint8_t n = 0;
    return inject_states(
        [&](int arm) {
          b[b.size() - 1] = n++;
          return arm == 0 ? b : std::vector<uint8_t>();
        },
        0.5, 0.0);
  });
  // The flood's messages are bad_mac; the real master's states queued behind them may come out
  // older than the window (expired): that is the flood taking availability, not an acceptance.
  expect_rejected_as(flood.slave, {Reject::kBadMac}, "flood");
  EXPECT_LT(flood.excursion_m, kStill) << "PSM1 followed the flood";
  std::printf("[ flood    ] %lld sent in 0.5 s, %lld reached the slave and were rejected; the slave %s\n",
              static_cast<long long>(flood.sent), static_cast<long long>(flood.slave.rejected),
              flood.held ? "lost the master's state under it and held (availability is not protected)"
                         : "kept the master's state (no hold)");

  EXPECT_TRUE(slave_.alive()) << logs();
  EXPECT_TRUE(master_.alive()) << logs();
  const int status = slave_.stop(5.0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << slave_.text();
  master_.stop(5.0);
}

TEST_F(AttackSuite, ModifiedIntentAndDelayedStatesAreRefusedAndTheSlaveHolds) {
  start(30);
  ASSERT_TRUE(wait_master_time(3.0, 20.0)) << logs();
  ASSERT_TRUE(wait_until([&] { return slave_side_.fsm_state() == static_cast<int>(FsmState::kTeleopActive); }, 2.0)) << logs();

  const uint64_t flipped_from = relay_.states_forwarded;
  const ClassResult flipped = measure("bit-flip", [&] {
    relay_.set(RelayMode::kFlipBit);
    sleep_s(1.2);
    relay_.set(RelayMode::kPass);
    return static_cast<int64_t>(relay_.states_forwarded - flipped_from);
  });
  expect_rejected_as(flipped.slave, {Reject::kBadMac}, "bit-flip");
  EXPECT_TRUE(flipped.held) << "no valid state for 1.2 s: the slave must hold\n" << logs();
  EXPECT_LT(flipped.excursion_m, kStill);

  const uint64_t delayed_from = relay_.states_forwarded;
  const ClassResult delayed = measure("delay 800 ms", [&] {
    relay_.set(RelayMode::kDelay);
    sleep_s(1.2);
    relay_.set(RelayMode::kPass);
    sleep_s(0.9);  // the last held-back ones go out
    return static_cast<int64_t>(relay_.states_forwarded - delayed_from);
  });
  expect_rejected_as(delayed.slave, {Reject::kExpired}, "delay");
  EXPECT_LT(delayed.excursion_m, kStill);
  // Held since the bit flips (the operator's reset has not come): the FSM stays in its fault.
  EXPECT_EQ(slave_side_.fsm_state(), static_cast<int>(FsmState::kFault)) << logs();
  const int status = slave_.stop(5.0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << slave_.text();
  master_.stop(5.0);
}

}  // namespace
