#include "core/stitch/touch_selection.h"

namespace suture {

void touch_reset(TouchSelection& t) {
  t.stage = TouchStage::kWaitInsertion;
  t.above = 0;
  t.rejection = StitchRejection::kNone;
}

namespace {

Vec3 surface_point(const TouchSettings& s, const Pose& tip, double force_norm_N) {
  if (!(s.tissue_stiffness_N_per_m > 0.0)) return tip.p;
  return tip.p - tip.R.col(2) * (force_norm_N / s.tissue_stiffness_N_per_m);
}

}  // namespace

TouchResult touch_update(TouchSelection& t, const Pose& tip, double force_norm_N) {
  const bool pressing = force_norm_N > t.settings.threshold_N;
  t.above = pressing ? t.above + 1 : 0;
  const bool touched = t.above == t.settings.debounce_ticks;
  switch (t.stage) {
    case TouchStage::kWaitInsertion:
      if (!touched) return TouchResult::kNothing;
      t.selection.insertion_point = surface_point(t.settings, tip, force_norm_N);
      t.selection.insertion_finger = tip.R.col(2);
      t.stage = TouchStage::kWaitRelease;
      return TouchResult::kInsertionRecorded;
    case TouchStage::kWaitRelease:
      if (force_norm_N < 0.5 * t.settings.threshold_N) {
        t.stage = TouchStage::kWaitExtraction;
        t.above = 0;
      }
      return TouchResult::kNothing;
    case TouchStage::kWaitExtraction: {
      if (!touched) return TouchResult::kNothing;
      t.selection.extraction_point = surface_point(t.settings, tip, force_norm_N);
      t.selection.extraction_finger = tip.R.col(2);
      t.rejection = make_stitch_frame(t.selection, t.limits, &t.frame);
      if (t.rejection == StitchRejection::kNone) {
        t.stage = TouchStage::kDone;
        return TouchResult::kStitchAccepted;
      }
      t.stage = TouchStage::kRestartAfterRelease;  // refused: lift, then select both points again
      return TouchResult::kStitchRejected;
    }
    case TouchStage::kRestartAfterRelease:
      if (force_norm_N < 0.5 * t.settings.threshold_N) {
        t.stage = TouchStage::kWaitInsertion;
        t.above = 0;
      }
      return TouchResult::kNothing;
    case TouchStage::kDone:
      return TouchResult::kNothing;
  }
  return TouchResult::kNothing;
}

}  // namespace suture
