// `suture identify`: the excitation run on the simulated robot and the friction fit from a log
// of joint states (docs/models.md, "Friction identification").
#include <lcm/eventlog.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "app/commands.h"
#include "app/config_file.h"
#include "app/run_config.h"
#include "core/model/friction_file.h"
#include "core/model/friction_identification.h"
#include "core/robot/arm_set.h"
#include "msgs/lcm_bus.h"
#include "sim_hal/friction_excitation.h"
#include "suture_msgs_joint_state_t.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture identify excite --config FILE --log LOG [--seconds S]\n"
    "       suture identify friction --config FILE --log LOG [--out FILE]\n"
    "  excite    drive every simulated arm of FILE (/hal/backend \"sim\") through a sum of sines in\n"
    "            POSITION mode for S seconds (default 60) and log <ARM>/measured_js every tick\n"
    "  friction  fit Coulomb, viscous and width per joint from the <ARM>/measured_js of LOG\n"
    "            (effort - RNEA of FILE's URDFs), print the table and write the file\n"
    "            /assist/friction/file reads (default: friction.json)\n";

struct Options {
  const char* action = nullptr;
  const char* config = nullptr;
  const char* log = nullptr;
  const char* out = "friction.json";
  double seconds = 60.0;
};

bool parse(int argc, char** argv, Options* o) {
  if (argc < 2) return false;
  o->action = argv[1];
  for (int i = 2; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--config") && has_value) o->config = argv[++i];
    else if (!std::strcmp(argv[i], "--log") && has_value) o->log = argv[++i];
    else if (!std::strcmp(argv[i], "--out") && has_value) o->out = argv[++i];
    else if (!std::strcmp(argv[i], "--seconds") && has_value) {
      char* end = nullptr;
      o->seconds = std::strtod(argv[++i], &end);
      if (end == argv[i] || *end || !(o->seconds > 0.0) || !std::isfinite(o->seconds)) {
        std::fprintf(stderr, "suture identify: --seconds: '%s' is not a number > 0\n", argv[i]);
        return false;
      }
    } else {
      std::fprintf(stderr, "suture identify: unknown or incomplete argument '%s'\n", argv[i]);
      return false;
    }
  }
  if (!o->config || !o->log) {
    std::fprintf(stderr, "suture identify %s: --config and --log are required\n", o->action);
    return false;
  }
  return true;
}

bool load(const char* path, RunConfig* config) {
  ConfigErrors errors;
  if (load_config(path, config, &errors)) return true;
  errors.print(stderr);
  return false;
}

int excite(const Options& o) {
  static RunConfig config;
  if (!load(o.config, &config)) return 1;
  if (config.hal.backend != HalBackend::kSim) {
    std::fprintf(stderr, "suture identify excite: %s: /hal/backend must be \"sim\" (a real arm's excitation is its own)\n",
                 o.config);
    return 1;
  }
  lcm_eventlog_t* log = lcm_eventlog_create(o.log, "w");
  if (!log) {
    std::fprintf(stderr, "suture identify excite: cannot write %s: %s\n", o.log, std::strerror(errno));
    return 1;
  }
  sim::ExcitationSettings settings;
  settings.seconds = o.seconds;
  int64_t event = 0, sequence[HAL_ARM_COUNT] = {};
  bool write_failed = false;
  std::vector<uint8_t> buffer;
  std::string error;
  const bool ok = sim::run_friction_excitation(
      sim::sim_backend_config_from(config), settings,
      [&](const hal_input_frame& in, const sim::SimBackend&) {
        for (int a = 0; a < HAL_ARM_COUNT; ++a) {
          if (!in.arm[a].present) continue;
          suture_msgs_joint_state_t msg{};
          msg.timestamp_ns = in.timestamp_ns;
          msg.hal_time_ns = in.timestamp_ns;
          msg.hal_sequence = static_cast<int64_t>(in.sequence);
          msg.sequence = sequence[a]++;
          msg.arm = static_cast<int8_t>(a);
          msg.count = static_cast<int8_t>(in.arm[a].axis_count);
          for (int i = 0; i < in.arm[a].axis_count && i < 8; ++i) {
            msg.position[i] = in.arm[a].position[i];
            msg.velocity[i] = in.arm[a].velocity[i];
            msg.effort[i] = in.arm[a].effort[i];
            msg.axis_status[i] = static_cast<int32_t>(in.arm[a].axis_status[i]);
          }
          buffer.resize(static_cast<size_t>(suture_msgs_joint_state_t_encoded_size(&msg)));
          suture_msgs_joint_state_t_encode(buffer.data(), 0, static_cast<int>(buffer.size()), &msg);
          const char* channel = msgs::channel::measured_js(a);
          lcm_eventlog_event_t e{};
          e.eventnum = event++;
          e.timestamp = in.timestamp_ns / 1000;
          e.channellen = static_cast<int32_t>(std::strlen(channel));
          e.datalen = static_cast<int32_t>(buffer.size());
          e.channel = const_cast<char*>(channel);
          e.data = buffer.data();
          if (lcm_eventlog_write_event(log, &e) != 0) write_failed = true;
        }
      },
      &error);
  lcm_eventlog_destroy(log);
  if (!ok) {
    std::fprintf(stderr, "suture identify excite: %s: %s\n", o.config, error.c_str());
    return 1;
  }
  if (write_failed) {
    std::fprintf(stderr, "suture identify excite: writing %s failed\n", o.log);
    return 1;
  }
  std::printf("%lld joint states over %.1f s in %s\n", static_cast<long long>(event), o.seconds, o.log);
  return 0;
}

int friction(const Options& o) {
  static RunConfig config;
  if (!load(o.config, &config)) return 1;
  static ArmSet arms;
  std::string error;
  if (!load_arm_set(config, &arms, &error)) {
    std::fprintf(stderr, "suture identify friction: %s\n", error.c_str());
    return 1;
  }
  lcm_eventlog_t* log = lcm_eventlog_create(o.log, "r");
  if (!log) {
    std::fprintf(stderr, "suture identify friction: cannot read %s: %s\n", o.log, std::strerror(errno));
    return 1;
  }
  ExcitationSamples samples[kArmCount];
  uint64_t rejected = 0;
  int64_t first_rejected = -1;
  while (lcm_eventlog_event_t* e = lcm_eventlog_read_next_event(log)) {
    const std::string channel(e->channel, static_cast<size_t>(e->channellen));
    for (int a = 0; a < kArmCount; ++a) {
      if (channel != msgs::channel::measured_js(a)) continue;
      suture_msgs_joint_state_t msg{};
      const int n = arms.model[a].dof;
      if (suture_msgs_joint_state_t_decode(e->data, 0, e->datalen, &msg) < 0 || msg.arm != a || msg.count != n) {
        if (first_rejected < 0) first_rejected = e->eventnum;
        ++rejected;
        break;
      }
      bool finite = true;
      for (int i = 0; i < n; ++i) {
        finite = finite && std::isfinite(msg.position[i]) && std::isfinite(msg.velocity[i]) && std::isfinite(msg.effort[i]);
      }
      if (!finite || !arms.present[a]) {
        if (!finite && first_rejected < 0) first_rejected = e->eventnum;
        if (!finite) ++rejected;
        break;
      }
      ExcitationSamples& s = samples[a];
      s.time_s.push_back(msg.hal_time_ns * 1e-9);
      s.q.push_back(Eigen::Map<const JointVector>(msg.position, n));
      s.qd.push_back(Eigen::Map<const JointVector>(msg.velocity, n));
      s.effort.push_back(Eigen::Map<const JointVector>(msg.effort, n));
      suture_msgs_joint_state_t_decode_cleanup(&msg);
      break;
    }
    lcm_eventlog_free_event(e);
  }
  lcm_eventlog_destroy(log);
  if (rejected) {
    std::fprintf(stderr, "suture identify friction: %s: %llu joint states rejected (undecodable, wrong arm or axis "
                 "count, or non-finite; the first is event %lld); fitting the rest\n",
                 o.log, static_cast<unsigned long long>(rejected), static_cast<long long>(first_rejected));
  }
  FrictionFileEntry entries[kFrictionFileArms];
  const char* const names[kFrictionFileArms] = {arm_name(0), arm_name(1), arm_name(2), arm_name(3)};
  int arms_fitted = 0;
  std::printf("%-5s %-24s %10s %10s %10s %10s %10s %10s %s\n", "arm", "joint", "coulomb", "viscous", "width",
              "inertia", "rms_fit", "rms_effort", "(URDF coulomb, viscous)");
  for (int a = 0; a < kArmCount; ++a) {
    if (!arms.present[a] || samples[a].time_s.size() < 100) continue;
    const RobotModel& model = arms.model[a];
    const std::vector<JointFrictionFit> fits = identify_arm_friction(model, samples[a]);
    FrictionFileEntry& entry = entries[a];
    entry.present = true;
    entry.friction = arms.friction[a];
    for (int i = 0; i < model.dof; ++i) {
      std::snprintf(entry.joint_name[i], kNameLength, "%s", model.joint_name[i]);
      const JointFrictionFit& f = fits[i];
      if (f.excited) {
        entry.friction.joint[i] = f.friction;
        std::printf("%-5s %-24s %10.4g %10.4g %10.4g %10.3g %10.3g %10.3g (%g, %g)\n", names[a], model.joint_name[i],
                    f.friction.coulomb, f.friction.viscous, f.friction.velocity_width, f.inertia, f.rms_residual,
                    f.rms_effort, model.friction[i], model.damping[i]);
      } else {
        std::printf("%-5s %-24s not excited (kept the configured model)\n", names[a], model.joint_name[i]);
      }
    }
    ++arms_fitted;
  }
  if (!arms_fitted) {
    std::fprintf(stderr, "suture identify friction: %s: no arm of %s has 100 or more joint states in it\n", o.log,
                 o.config);
    return 1;
  }
  if (!write_friction_file(o.out, entries, names, &error)) {
    std::fprintf(stderr, "suture identify friction: %s\n", error.c_str());
    return 1;
  }
  std::printf("wrote %s (%d arm%s); use it with /assist/friction/file\n", o.out, arms_fitted, arms_fitted == 1 ? "" : "s");
  return 0;
}

}  // namespace

int identify_command(int argc, char** argv) {
  Options o;
  if (argc >= 2 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h"))) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (!parse(argc, argv, &o)) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  if (!std::strcmp(o.action, "excite")) return excite(o);
  if (!std::strcmp(o.action, "friction")) return friction(o);
  std::fprintf(stderr, "suture identify: unknown action '%s'\n%s", o.action, kUsage);
  return 2;
}

}  // namespace suture::app
