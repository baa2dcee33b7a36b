// `suture world probe`: drives the needle, held by an ideal grasp, along a prescribed motion
// through the phantom of a configuration and prints the tissue's forces on it by cause (in the
// needle-tip frame), the channel's deviation, the strain energy and the events.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "app/commands.h"
#include "app/config_file.h"
#include "app/world_motion.h"
#include "app/run_config.h"
#include "sim_hal/sim_backend.h"
#include "sim_hal/world.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture world probe --config FILE --motion MOTION.json [--dt S] [--json]\n"
    "  Drives the needle, held by an ideal grasp, through the phantom of FILE along MOTION.json:\n"
    "  a list of {\"t\": s, \"position\": [x, y, z] m, \"orientation\": [w, x, y, z]} of the needle\n"
    "  frame in the stitch frame (origin at the centre of the needle's circle through the\n"
    "  phantom's marks, x from the extraction to the insertion mark, z out of the tissue).\n"
    "  The world steps every --dt seconds (default 0.001) between the entries; one row is\n"
    "  printed per entry: the tissue's forces ON the needle in the needle-tip frame (x tangent,\n"
    "  y circle normal, z radially out) by cause, the channel's deviation from the needle's\n"
    "  arc, the tip's deflection, the strain energy, the roof's load and capacity, and the\n"
    "  events since the previous entry. docs/sim_world.md describes the model and the frames.\n";

struct Options {
  const char* config = nullptr;
  const char* motion = nullptr;
  double dt_s = 0.001;
  bool json = false;
};

int usage_error(const char* message) {
  std::fprintf(stderr, "suture world probe: %s\n%s", message, kUsage);
  return 2;
}

bool parse_options(int argc, char** argv, Options* o, int* exit_code) {
  for (int i = 2; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--config") && has_value) {
      o->config = argv[++i];
    } else if (!std::strcmp(argv[i], "--motion") && has_value) {
      o->motion = argv[++i];
    } else if (!std::strcmp(argv[i], "--dt") && has_value) {
      char* end = nullptr;
      o->dt_s = std::strtod(argv[++i], &end);
      if (*end != '\0' || !std::isfinite(o->dt_s) || o->dt_s <= 0.0 || o->dt_s > 0.1) {
        *exit_code = usage_error("--dt must be a number of seconds in (0, 0.1]");
        return false;
      }
    } else if (!std::strcmp(argv[i], "--json")) {
      o->json = true;
    } else {
      std::fprintf(stderr, "suture world probe: unknown or incomplete option '%s'\n%s", argv[i], kUsage);
      *exit_code = 2;
      return false;
    }
  }
  if (!o->config || !o->motion) {
    *exit_code = usage_error("--config and --motion are required");
    return false;
  }
  return true;
}

// The stitch frame of the phantom's marks for the needle radius r (core/stitch/stitch_frame.h
// states the same construction for the controller's touched points).
Pose phantom_stitch_frame(const sim::World& world) {
  const sim::TissueState& t = world.tissue();
  const double r = world.params().needle.radius_m;
  const Vec3 chord = t.insertion_mark_world - t.extraction_mark_world;
  const double half_chord = 0.5 * chord.norm();
  const Vec3 z = t.surface_frame_world.R.col(2);
  const Vec3 x = chord.normalized();
  const Vec3 y = z.cross(x);
  Pose frame;
  frame.R.col(0) = x;
  frame.R.col(1) = y;
  frame.R.col(2) = z;
  const double rise = std::sqrt(std::max(0.0, r * r - half_chord * half_chord));
  frame.p = 0.5 * (t.insertion_mark_world + t.extraction_mark_world) + rise * z;
  return frame;
}

void append_event_names(uint32_t events, std::string* out) {
  const struct {
    uint32_t bit;
    const char* name;
  } names[] = {{sim::kNeedleEventPuncture, "puncture"},       {sim::kNeedleEventExit, "exit"},
               {sim::kNeedleEventTear, "tear"},               {sim::kNeedleEventCutTurn, "cut_turn"},
               {sim::kNeedleEventShaftSlip, "shaft_slip"},    {sim::kNeedleEventPassedThrough, "passed_through"}};
  for (const auto& n : names) {
    if (!(events & n.bit)) continue;
    if (!out->empty()) *out += ",";
    *out += n.name;
  }
}

struct Row {
  double t_s = 0.0;
  const char* phase = "";
  sim::NeedleForceSplit split;
  double embedded_m = 0.0, channel_deviation_m = 0.0, tip_deflection_m = 0.0;
  double strain_energy_j = 0.0, roof_load_n = 0.0, roof_capacity_n = 0.0;
  std::string events;
};

void print_vec_json(const char* key, const Vec3& v, bool comma) {
  std::printf("\"%s\": [%.9g, %.9g, %.9g]%s", key, v.x(), v.y(), v.z(), comma ? ", " : "");
}

void print_rows(const std::vector<Row>& rows, bool json) {
  if (json) {
    std::printf("[\n");
    for (size_t i = 0; i < rows.size(); ++i) {
      const Row& r = rows[i];
      std::printf("  {\"t\": %.9g, \"phase\": \"%s\", ", r.t_s, r.phase);
      print_vec_json("lateral_N", r.split.lateral_compression, true);
      print_vec_json("friction_N", r.split.friction, true);
      print_vec_json("cutting_N", r.split.cutting, true);
      print_vec_json("puncture_N", r.split.puncture, true);
      std::printf("\"out_of_tangent_N\": %.9g, \"embedded_m\": %.9g, \"channel_deviation_m\": %.9g, "
                  "\"tip_deflection_m\": %.9g, \"strain_energy_J\": %.9g, \"roof_load_N\": %.9g, "
                  "\"roof_capacity_N\": %.9g, \"events\": \"%s\"}%s\n",
                  sim::NeedleForceSplit::out_of_tangent(r.split.total), r.embedded_m, r.channel_deviation_m,
                  r.tip_deflection_m, r.strain_energy_j, r.roof_load_n, r.roof_capacity_n, r.events.c_str(),
                  i + 1 < rows.size() ? "," : "");
    }
    std::printf("]\n");
    return;
  }
  std::printf("# forces ON the needle, N, needle-tip frame (x tangent, y circle normal, z radial)\n");
  std::printf("%8s %-15s %25s %25s %25s %25s %8s %7s %7s %7s %9s %13s  %s\n", "t_s", "phase",
              "lateral x y z", "friction x y z", "cutting x y z", "puncture x y z", "f_nt_N", "emb_mm",
              "dev_mm", "tip_mm", "energy_uJ", "roof_N/cap_N", "events");
  for (const Row& r : rows) {
    auto v = [](const Vec3& f) {
      char text[64];
      std::snprintf(text, sizeof text, "%8.4f %8.4f %8.4f", f.x(), f.y(), f.z());
      return std::string(text);
    };
    std::printf("%8.3f %-15s %25s %25s %25s %25s %8.4f %7.3f %7.4f %7.4f %9.3f %6.3f/%6.3f  %s\n", r.t_s, r.phase,
                v(r.split.lateral_compression).c_str(), v(r.split.friction).c_str(), v(r.split.cutting).c_str(),
                v(r.split.puncture).c_str(), sim::NeedleForceSplit::out_of_tangent(r.split.total),
                r.embedded_m * 1e3, r.channel_deviation_m * 1e3, r.tip_deflection_m * 1e3, r.strain_energy_j * 1e6,
                r.roof_load_n, r.roof_capacity_n, r.events.c_str());
  }
}

}  // namespace

int world_command(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    std::printf("%s", kUsage);
    return argc < 2 ? 2 : 0;
  }
  if (std::strcmp(argv[1], "probe") != 0) {
    std::fprintf(stderr, "suture world: unknown action '%s'\n%s", argv[1], kUsage);
    return 2;
  }
  Options options;
  int exit_code = 0;
  if (!parse_options(argc, argv, &options, &exit_code)) return exit_code;

  RunConfig config;
  ConfigErrors errors;
  if (!load_config(options.config, &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  std::vector<MotionKeyframe> motion;
  std::string error;
  if (!load_motion(options.motion, &motion, &error)) {
    std::fprintf(stderr, "suture world probe: %s\n", error.c_str());
    return 1;
  }
  sim::WorldParams params = sim::sim_backend_config_from(config, config.sim).world_params;
  params.grasp.initial_holder = -1;
  sim::World world;
  if (!world.init(params, static_cast<unsigned>(config.sim.seed), &error)) {
    std::fprintf(stderr, "suture world probe: %s: %s\n", options.config, error.c_str());
    return 1;
  }

  const Pose stitch = phantom_stitch_frame(world);
  const double dt = options.dt_s;
  Pose previous = stitch * motion_pose_at(motion, motion.front().t_s);
  world.place_needle(previous);
  std::vector<Row> rows;
  uint32_t events = 0;
  double t = motion.front().t_s;
  for (size_t k = 0; k < motion.size(); ++k) {
    // Steps of at most dt up to this entry, the last one landing on it.
    while (t < motion[k].t_s - 1e-12) {
      const double h = std::min(dt, motion[k].t_s - t);
      t += h;
      const Pose pose = stitch * motion_pose_at(motion, t);
      const Eigen::AngleAxisd turn(pose.R * previous.R.transpose());
      world.drive_needle(pose, (pose.p - previous.p) / h, turn.angle() * turn.axis() / h, h);
      events |= world.needle().events;
      previous = pose;
    }
    if (k == 0) {
      world.drive_needle(previous, Vec3::Zero(), Vec3::Zero(), 0.0);
      events |= world.needle().events;
    }
    const sim::NeedleState& n = world.needle();
    Row row;
    row.t_s = motion[k].t_s;
    row.phase = sim::needle_phase_name(n.phase);
    row.split = world.needle_force_split();
    row.embedded_m = n.inserted_length_m;
    row.channel_deviation_m = world.needle_channel_deviation_m();
    row.tip_deflection_m = n.tip_deflection_m;
    row.strain_energy_j = n.strain_energy_j;
    row.roof_load_n = n.roof_load_n;
    row.roof_capacity_n = n.roof_capacity_n;
    append_event_names(events, &row.events);
    events = 0;
    rows.push_back(row);
  }
  print_rows(rows, options.json);
  return 0;
}

}  // namespace suture::app
