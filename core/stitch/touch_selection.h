// Force-based stitch selection (Sec. III-A): with the fingers orthogonal to the tissue the
// surgeon touches the insertion point, lifts, then touches the extraction point. A touch is the
// slave force norm rising above rho_s for a few consecutive ticks; the tool-tip position and its
// finger direction (the tip frame's +z axis, into the tissue) are recorded at that instant. The
// next touch counts only after the force fell below half of rho_s (the tool was lifted).
// With a known tissue stiffness the point is corrected for the indentation (TouchSettings).
#pragma once

#include "core/model/model.h"
#include "core/stitch/stitch_frame.h"

namespace suture {

struct TouchSettings {
  double threshold_N = 0.5;   // rho_s: above the 0.1 N sensor resolution, below tissue damage
  int debounce_ticks = 5;
  // The fingers are already in the tissue when the force reaches rho_s: by force / k for a
  // tissue of stiffness k. With k > 0 the recorded point is moved back along the finger by that
  // much (the surface where the touch began); 0 records the tip where it is.
  double tissue_stiffness_N_per_m = 0.0;
};

// kWaitRelease lifts between the two points; kRestartAfterRelease after a refused selection.
enum class TouchStage : uint8_t { kWaitInsertion, kWaitRelease, kWaitExtraction, kRestartAfterRelease, kDone };

enum class TouchResult : uint8_t { kNothing, kInsertionRecorded, kStitchAccepted, kStitchRejected };

struct TouchSelection {
  TouchSettings settings;
  StitchLimits limits;
  TouchStage stage = TouchStage::kWaitInsertion;
  int above = 0;
  StitchSelection selection;
  StitchFrame frame;
  StitchRejection rejection = StitchRejection::kNone;
};

void touch_reset(TouchSelection& t);
// One tick: tip pose (frame of the points, e.g. world) and the slave force norm.
TouchResult touch_update(TouchSelection& t, const Pose& tip, double force_norm_N);

}  // namespace suture
