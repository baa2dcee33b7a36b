// The study with the collision monitor and the simulator's instrument contact on (issue 16):
// one trial as the study runs it (config/study.json, the real loop, the virtual surgeon), its
// collision figures (app/study/study_collisions.h) against the simulator's own contact, an
// independent computation (closed-form segment distances and a penalty force, not libccd).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "app/config_file.h"
#include "app/study/study_records.h"
#include "app/study/study_trial.h"
#include "core/assist/assist_config.h"
#include "sim_hal/sim_backend.h"
#include "sim_hal/surgeon/subject.h"
#include "test/support/study_setup.h"

using namespace suture;

namespace {

app::StudySetup setup_with_monitor_and_contact() {
  app::StudySetup setup;
  std::string error;
  EXPECT_TRUE(test_support::load_study_setup(SUTURE_SOURCE_DIR "/config/study.json", &setup, &error, [](RunConfig& c) {
    c.safety.collision.enabled = true;
    c.sim.instrument_contact = true;
  })) << error;
  return setup;
}

}  // namespace

// PSM2 waits for the hand-over where PSM1's whole insertion clears it (the monitor's margin and
// 2 mm, study_handover.h): through the selection and the insertion the simulator's contact force
// stays zero, and the monitor's least distance over those ticks is positive, which is the same
// statement by the other computation (a capsule pair overlaps exactly when the contact pushes).
TEST(StudyCollisions, WithTheMonitorAndContactOnPsm2WaitsContactFreeUntilTheHandOver) {
  const app::StudySetup setup = setup_with_monitor_and_contact();
  ASSERT_TRUE(setup.settings.collision.enabled);
  const sim::SubjectParams subject = sim::sample_subject(1, 1, sim::SubjectSpreads::none());
  app::TrialResult r;
  std::string error;
  ASSERT_TRUE(app::run_trial(setup, subject, ParadigmKind::kSupervised, 0, 0, nullptr, &r, &error)) << error;
  const app::TrialCollisions& c = r.collisions;
  std::printf("[ figures ] supervised trial, monitor and contact on: %s; least before the hand-over %.2f mm, "
              "overall %.2f mm; contact before %.2f N, from the hand-over %.2f N; scalings %d (%llu ticks), "
              "refusals %d %s\n",
              r.success ? "success" : r.failure.c_str(), c.least_before_handover_m * 1e3,
              [&] {
                double least = c.least_m[0];
                for (double d : c.least_m) least = d < least ? d : least;
                return least * 1e3;
              }(),
              c.contact_before_handover_max_N, c.contact_from_handover_max_N, c.scalings,
              static_cast<unsigned long long>(c.scaled_ticks), c.refusals, c.refusal.c_str());
  EXPECT_TRUE(r.insertion.run);
  EXPECT_TRUE(r.exited) << r.failure;
  EXPECT_EQ(c.contact_before_handover_max_N, 0.0);
  EXPECT_GT(c.least_before_handover_m, 0.0);
  // Recorded below the cap: the instruments did come within 0.1 m of each other.
  EXPECT_LT(c.least_before_handover_m, app::kTrialCollisionDistanceCap_m);
  // The records carry it (trials.csv's columns).
  const std::string row = app::trials_csv_row(r), header = app::trials_csv_header();
  EXPECT_NE(header.find("collision_least_before_handover_m"), std::string::npos);
  EXPECT_NE(header.find("true_instrument_contact_before_handover_max_N"), std::string::npos);
}

// The study as config/study.json and the defaults run it (issue 16: the monitor and the contact
// on): for a study-sized trial of every paradigm (the error-free subject; telemanipulation too
// since its straight push keeps to the depth the needle allows), PSM2 takes the needle at the hand-over and the
// extraction runs, the simulator's contact force on the instruments is zero before the hand-over,
// and the least PSM1-PSM2 distance before it (the controller's own capsules and libccd distances,
// the selection and the whole insertion) stays above the controller's margin, with no hard-limit
// stop in the trial.
TEST(StudyCollisions, ByDefaultEveryParadigmHandsOverWithTheInstrumentsApartBeforeIt) {
  app::StudySetup setup;
  std::string error;
  ASSERT_TRUE(test_support::load_study_setup(SUTURE_SOURCE_DIR "/config/study.json", &setup, &error)) << error;
  ASSERT_TRUE(setup.settings.collision.enabled);
  ASSERT_TRUE(setup.config.sim.instrument_contact);
  const RunConfig defaults;
  EXPECT_TRUE(defaults.safety.collision.enabled);
  EXPECT_TRUE(defaults.sim.instrument_contact);
  const sim::SubjectParams subject = sim::sample_subject(1, 1, sim::SubjectSpreads::none());
  const ParadigmKind paradigms[] = {ParadigmKind::kTelemanipulation, ParadigmKind::kSupervised, ParadigmKind::kSharedVirtualFixture,
                                    ParadigmKind::kSharedMapping};
  for (ParadigmKind paradigm : paradigms) {
    SCOPED_TRACE(paradigm_name(paradigm));
    app::TrialResult r;
    ASSERT_TRUE(app::run_trial(setup, subject, paradigm, 0, 0, nullptr, &r, &error)) << error;
    const app::TrialCollisions& c = r.collisions;
    std::printf("[ figures ] %s: %s; least before the hand-over %.2f mm; contact before %.2f N, from %.2f N; "
                "scalings %d, refusals %d %s\n",
                paradigm_name(paradigm), r.success ? "success" : r.failure.c_str(), c.least_before_handover_m * 1e3,
                c.contact_before_handover_max_N, c.contact_from_handover_max_N, c.scalings, c.refusals,
                c.refusal.c_str());
    ASSERT_TRUE(r.insertion.run);
    ASSERT_TRUE(r.exited) << r.failure;
    EXPECT_EQ(r.failure.find("PSM2 did not"), std::string::npos) << r.failure;
    EXPECT_TRUE(r.extraction.run) << r.failure;
    EXPECT_EQ(c.contact_before_handover_max_N, 0.0);
    EXPECT_GT(c.least_before_handover_m, setup.settings.collision.margin_m);
    EXPECT_EQ(c.refusals, 0) << c.refusal;
  }
}
