// `suture study`: the simulated user study of the four paradigms (the main job, `make run`).
// Every check of the options and the set-up runs before the first trial, so a bad input costs
// nothing; results are written as each trial ends (trials.csv) and at the end (results.json).
// SIGINT or SIGTERM stops it between trials: the running trials finish, the results of the
// completed ones are written (marked partial), the log merged, and the exit status is 128 + the
// signal. A second SIGINT ends it at once (the default action, restored by the first).
// `--shard K/N` runs a share of the trials (study_plan.h), `--set KEY=VALUE` overrides a
// configuration key (app/config_overrides.h), and `suture study merge` combines shards
// (study_merge.h); docs/results.md, "Scale out".
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <thread>
#include <vector>

#include "app/commands.h"
#include "app/config_overrides.h"
#include "app/install_paths.h"
#include "app/study/study_bite.h"
#include "app/study/study_log.h"
#include "app/study/study_manifest.h"
#include "app/study/study_merge.h"
#include "app/study/study_plan.h"
#include "app/study/study_records.h"
#include "app/study/study_report.h"
#include "app/study/study_runner.h"
#include "app/study/study_trial.h"
#include "core/assist/assist_config.h"
#include "core/robot/arm_set.h"
#include "hal/monotonic_clock.h"
#include "sim_hal/sim_backend.h"
#include "sim_hal/surgeon/subject.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture study [--config FILE] [--set KEY=VALUE]... [--subjects N] [--seed S] [--paradigms LIST]\n"
    "                    [--shard K/N] [--out DIR] [--jobs N] [--realtime] [--lcm-url URL] [--no-log] [--quiet]\n"
    "       suture study merge --out DIR SHARD_DIR...\n"
    "  The simulated user study (docs/results.md): N virtual surgeons (default 30) each select a\n"
    "  stitch by touching the phantom's marks and stitch it once with every paradigm, in a random\n"
    "  order per subject, through the real loop, FSM, controllers and simulated HAL.\n"
    "  --config FILE     configuration (default config/study.json, installed: its etc/suture/study.json)\n"
    "  --set KEY=VALUE   override a configuration key, validated as in the file (repeatable), e.g.\n"
    "                    --set /sim/phantom/marks_separation_m=0.009 --set /assist/extraction_angle_rad=0.7\n"
    "  --subjects N      number of subjects, 1..100000 (default /study/subjects of the configuration: 30)\n"
    "  --seed S          seed of the subjects and their trials (default 1)\n"
    "  --paradigms LIST  comma-separated subset of telemanipulation,supervised,shared_vf,shared_mapping\n"
    "  --shard K/N       run shard K of N (1 <= K <= N): the subjects s with s mod N = K - 1, each trial as in\n"
    "                    the whole study; combine the N folders with `suture study merge`\n"
    "  --out DIR         output folder (default out/study; not / or ''): study.json, results.json, trials.csv,\n"
    "                    study.lcmlog\n"
    "  --jobs N          trials run on N threads (default: one per CPU); the results do not depend on it\n"
    "  --realtime        pace the simulation to the wall clock and publish live on LCM (watch it: suture view,\n"
    "                    then http://localhost:8765/; or make spy)\n"
    "  --lcm-url URL     the live bus of --realtime (default $LCM_DEFAULT_URL or udpm ttl=0)\n"
    "  --no-log          do not write the LCM log\n"
    "  --quiet           no progress lines\n"
    "  merge             check that the SHARD_DIRs are the N shards of one study, each once and complete, and\n"
    "                    write into DIR what one whole run writes (results equal to it but the wall time)\n";

const char kMergeUsage[] =
    "usage: suture study merge --out DIR [--quiet] SHARD_DIR...\n"
    "  Combines the folders of `suture study --shard K/N` (every K from 1 to N, each once) into DIR:\n"
    "  trials.csv, results.json, study.json and study.lcmlog as one whole run writes them.\n";

struct StudyOptions {
  std::string config = default_config_file("study.json");
  std::vector<ConfigOverride> overrides;
  std::vector<std::string> override_texts;  // as given, for study.json
  int subjects = 0;  // 0: the configuration's /study/subjects
  StudyShard shard;
  unsigned long long seed = 1;
  std::vector<ParadigmKind> paradigms = {ParadigmKind::kTelemanipulation, ParadigmKind::kSupervised,
                                         ParadigmKind::kSharedVirtualFixture, ParadigmKind::kSharedMapping};
  std::string out = "out/study";
  bool realtime = false;
  std::string lcm_url;
  bool log = true;
  bool quiet = false;
  int jobs = 0;  // 0: one thread per CPU
};

bool parse_int(const char* text, long long lo, long long hi, long long* out) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(text, &end, 10);
  if (errno != 0 || end == text || *end != '\0' || v < lo || v > hi) return false;
  *out = v;
  return true;
}

// "" (which would write into /) or a path that resolves to / (e.g. "//", "/tmp/..", or "." there):
// the study's files and its log do not belong at the top of the file system.
bool names_the_root_or_nothing(const std::string& dir) {
  if (dir.empty()) return true;
  char resolved[PATH_MAX];
  return ::realpath(dir.c_str(), resolved) && std::strcmp(resolved, "/") == 0;
}

// Returns 0 to run, or the exit code (usage printed).
int parse_options(int argc, char** argv, StudyOptions* o) {
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const bool has_value = i + 1 < argc;
    long long v = 0;
    if (!std::strcmp(a, "--help")) {
      std::fputs(kUsage, stdout);
      return -1;
    } else if (!std::strcmp(a, "--config") && has_value) {
      o->config = argv[++i];
    } else if (!std::strcmp(a, "--subjects") && has_value) {
      if (!parse_int(argv[++i], 1, 100000, &v)) {
        std::fprintf(stderr, "suture study: --subjects '%s': expected a whole number of subjects in [1, 100000]\n", argv[i]);
        return 2;
      }
      o->subjects = static_cast<int>(v);
    } else if (!std::strcmp(a, "--seed") && has_value) {
      if (!parse_int(argv[++i], 0, (1ll << 62), &v)) {
        std::fprintf(stderr, "suture study: --seed '%s': expected a non-negative whole number\n", argv[i]);
        return 2;
      }
      o->seed = static_cast<unsigned long long>(v);
    } else if (!std::strcmp(a, "--paradigms") && has_value) {
      o->paradigms.clear();
      std::string list = argv[++i];
      size_t start = 0;
      while (start <= list.size()) {
        const size_t comma = std::min(list.find(',', start), list.size());
        const std::string name = list.substr(start, comma - start);
        ParadigmKind kind;
        if (!paradigm_from_name(name.c_str(), &kind)) {
          std::fprintf(stderr,
                       "suture study: --paradigms: unknown paradigm '%s' (expected telemanipulation, supervised, "
                       "shared_vf or shared_mapping)\n",
                       name.c_str());
          return 2;
        }
        if (std::find(o->paradigms.begin(), o->paradigms.end(), kind) != o->paradigms.end()) {
          std::fprintf(stderr, "suture study: --paradigms: '%s' is listed twice\n", name.c_str());
          return 2;
        }
        o->paradigms.push_back(kind);
        start = comma + 1;
      }
    } else if (!std::strcmp(a, "--set") && has_value) {
      ConfigOverride given;
      std::string error;
      if (!parse_config_override(argv[++i], &given, &error)) {
        std::fprintf(stderr, "suture study: %s\n", error.c_str());
        return 2;
      }
      o->overrides.push_back(given);
      o->override_texts.push_back(argv[i]);
    } else if (!std::strcmp(a, "--shard") && has_value) {
      std::string error;
      if (!parse_study_shard(argv[++i], &o->shard, &error)) {
        std::fprintf(stderr, "suture study: %s\n", error.c_str());
        return 2;
      }
    } else if (!std::strcmp(a, "--jobs") && has_value) {
      if (!parse_int(argv[++i], 1, 256, &v)) {
        std::fprintf(stderr, "suture study: --jobs '%s': expected a number of threads in [1, 256]\n", argv[i]);
        return 2;
      }
      o->jobs = static_cast<int>(v);
    } else if (!std::strcmp(a, "--lcm-url") && has_value) {
      o->lcm_url = argv[++i];
    } else if (!std::strcmp(a, "--out") && has_value) {
      o->out = argv[++i];
    } else if (!std::strcmp(a, "--realtime")) {
      o->realtime = true;
    } else if (!std::strcmp(a, "--no-log")) {
      o->log = false;
    } else if (!std::strcmp(a, "--quiet")) {
      o->quiet = true;
    } else {
      const bool needs_value = !std::strcmp(a, "--config") || !std::strcmp(a, "--subjects") || !std::strcmp(a, "--seed") ||
                               !std::strcmp(a, "--paradigms") || !std::strcmp(a, "--out") ||
                               !std::strcmp(a, "--lcm-url") || !std::strcmp(a, "--jobs") ||
                               !std::strcmp(a, "--set") || !std::strcmp(a, "--shard");
      std::fprintf(stderr, "suture study: %s '%s'\n%s", needs_value ? "missing value for" : "unknown argument", a, kUsage);
      return 2;
    }
  }
  if (names_the_root_or_nothing(o->out)) {
    std::fprintf(stderr, "suture study: --out '%s': expected an output folder other than the root folder /\n",
                 o->out.c_str());
    return 2;
  }
  return 0;
}

// Creates the folder (and its parents) and checks a file can be written in it.
bool prepare_output(const std::string& dir, std::string* error) {
  std::string partial;
  for (size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!partial.empty() && ::mkdir(partial.c_str(), 0777) != 0 && errno != EEXIST) {
        *error = partial + ": cannot create the output folder: " + std::strerror(errno);
        return false;
      }
    }
    if (i < dir.size()) partial += dir[i];
  }
  const std::string probe = dir + "/.write-test";
  std::FILE* f = std::fopen(probe.c_str(), "w");
  if (!f) {
    *error = dir + ": the output folder is not writable: " + std::strerror(errno);
    return false;
  }
  std::fclose(f);
  ::unlink(probe.c_str());
  return true;
}

// The first SIGINT or SIGTERM received; the handler does nothing else (async-signal-safe).
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free atomic");

void request_stop(int signal_number) {
  int none = 0;
  g_stop_signal.compare_exchange_strong(none, signal_number);
}

void stop_on_signals() {
  struct sigaction action {};
  action.sa_handler = request_stop;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART | SA_RESETHAND;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

const char* signal_name(int signal_number) {
  return signal_number == SIGINT ? "SIGINT" : signal_number == SIGTERM ? "SIGTERM" : "a signal";
}

// Whether two paths name the same existing folder.
bool same_folder(const std::string& a, const std::string& b) {
  char ra[PATH_MAX], rb[PATH_MAX];
  return ::realpath(a.c_str(), ra) && ::realpath(b.c_str(), rb) && std::strcmp(ra, rb) == 0;
}

// `suture study merge --out DIR SHARD_DIR...`.
int merge_command(int argc, char** argv) {
  std::string out;
  bool quiet = false;
  std::vector<std::string> dirs;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    if (!std::strcmp(a, "--help")) {
      std::fputs(kMergeUsage, stdout);
      return 0;
    } else if (!std::strcmp(a, "--out") && i + 1 < argc) {
      out = argv[++i];
    } else if (!std::strcmp(a, "--quiet")) {
      quiet = true;
    } else if (a[0] == '-' && a[1] == '-') {
      std::fprintf(stderr, "suture study merge: %s '%s'\n%s", !std::strcmp(a, "--out") ? "missing value for" : "unknown argument",
                   a, kMergeUsage);
      return 2;
    } else {
      dirs.push_back(a);
    }
  }
  if (dirs.empty()) {
    std::fprintf(stderr, "suture study merge: no shard folders given (usage: suture study merge --out DIR SHARD_DIR...)\n");
    return 2;
  }
  if (out.empty() && !std::count(argv + 1, argv + argc, std::string("--out"))) {
    std::fprintf(stderr, "suture study merge: --out DIR is required (where the merged study goes)\n");
    return 2;
  }
  if (names_the_root_or_nothing(out)) {
    std::fprintf(stderr, "suture study merge: --out '%s': expected an output folder other than the root folder /\n",
                 out.c_str());
    return 2;
  }
  for (const std::string& dir : dirs) {
    if (same_folder(dir, out)) {
      std::fprintf(stderr, "suture study merge: --out '%s' is the shard folder %s: the merge would overwrite the shard\n",
                   out.c_str(), dir.c_str());
      return 2;
    }
  }
  MergedStudy merged;
  std::string error;
  if (!load_study_shards(dirs, &merged, &error)) {
    std::fprintf(stderr, "suture study merge: %s\n", error.c_str());
    return 2;
  }
  if (!prepare_output(out, &error)) {
    std::fprintf(stderr, "suture study merge: %s\n", error.c_str());
    return 1;
  }
  uint64_t log_events = 0;
  if (!write_merged_study(merged, out, &log_events, &error)) {
    std::fprintf(stderr, "suture study merge: %s\n", error.c_str());
    return 1;
  }
  const StudyIdentity& study = merged.manifest.study;
  if (!quiet) {
    const StudyCompletion completion{static_cast<int>(merged.trials.size()), study.planned_trials};
    print_summary_table(stdout, summarize(merged.trials, study.paradigms), completion);
    std::printf("\n");
  }
  std::printf("merged %zu shards: %zu trials of %d subjects, seed %llu, %.1f s simulated\n", dirs.size(),
              merged.trials.size(), study.subjects, study.seed, merged.sim_time_s);
  std::printf("results: %s/results.json\ntrials:  %s/trials.csv\nstudy:   %s/study.json\n", out.c_str(), out.c_str(),
              out.c_str());
  if (!merged.logs.empty()) {
    std::printf("log:     %s/study.lcmlog (%llu messages)\n", out.c_str(), static_cast<unsigned long long>(log_events));
  } else if (!merged.log_note.empty()) {
    std::printf("log:     none merged: %s\n", merged.log_note.c_str());
  }
  return 0;
}

}  // namespace

int study_command(int argc, char** argv) {
  if (argc > 1 && !std::strcmp(argv[1], "merge")) return merge_command(argc - 1, argv + 1);
  StudyOptions options;
  if (const int code = parse_options(argc, argv, &options)) return code < 0 ? 0 : code;
  if (options.jobs == 0) options.jobs = std::max(1u, std::thread::hardware_concurrency());

  static StudySetup setup;
  ConfigErrors errors;
  std::string effective_config;
  switch (load_config_with_overrides(options.config.c_str(), options.overrides, &setup.config, &effective_config,
                                     &errors)) {
    case ConfigLoadFailure::kNone:
      break;
    case ConfigLoadFailure::kFile:
      errors.print(stderr);
      return 1;
    case ConfigLoadFailure::kOverride:
      for (const std::string& m : errors.messages) std::fprintf(stderr, "suture study: %s\n", m.c_str());
      return 2;
  }
  if (options.subjects == 0) options.subjects = setup.config.study.subjects;
  if (options.shard.count > options.subjects) {
    std::fprintf(stderr, "suture study: --shard %d/%d: %d shards of %d subjects (a shard runs whole subjects: at most %d)\n",
                 options.shard.index, options.shard.count, options.shard.count, options.subjects, options.subjects);
    return 2;
  }
  std::string error;
  if (setup.config.hal.backend != HalBackend::kSim) {
    std::fprintf(stderr, "suture study: %s: /hal/backend: the study runs on the simulated HAL (\"sim\")\n",
                 options.config.c_str());
    return 2;
  }
  setup.config.sim.realtime = options.realtime;
  if (!derive_study_setup(&setup, &error)) {
    std::fprintf(stderr, "suture study: %s: %s\n", options.config.c_str(), error.c_str());
    return 1;
  }
  {  // The models load and the phantom is valid before anything runs.
    static ArmSet arms;
    if (!load_arm_set(setup.config, &arms, &error)) {
      std::fprintf(stderr, "suture study: %s: %s\n", options.config.c_str(), error.c_str());
      return 1;
    }
  }
  const BiteInputs bite_inputs = study_bite_inputs(setup);
  BiteGeometry bite;
  if (!bite_geometry(bite_inputs, &bite, &error)) {
    std::fprintf(stderr, "suture study: %s: %s\n", options.config.c_str(), error.c_str());
    return 2;
  }
  setup.phase_timeout_s = setup.config.study.phase_timeout_s;
  std::string live_url;
  if (options.realtime) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    live_url = !options.lcm_url.empty() ? options.lcm_url : (env && *env ? env : msgs::kDefaultUrl);
  } else if (!options.lcm_url.empty()) {
    std::fprintf(stderr, "suture study: --lcm-url needs --realtime (as fast as possible, the log is written directly)\n");
    return 2;
  }
  if (!prepare_output(options.out, &error)) {
    std::fprintf(stderr, "suture study: %s\n", error.c_str());
    return 1;
  }
  const std::string csv_path = options.out + "/trials.csv";
  const std::string json_path = options.out + "/results.json";

  const StudyConfig& study = setup.config.study;
  const sim::SubjectSpreads spreads{study.spread_grasp_offset, study.spread_touch, study.spread_start,
                                    study.spread_tremor, study.spread_judgement,
                                    study.spread_coordination};
  const std::vector<TrialSpec> plan = plan_study(options.seed, options.subjects, options.paradigms, spreads);
  const std::vector<TrialSpec> specs = shard_trials(plan, options.shard);
  StudyManifest manifest;
  manifest.study.config_hash = config_text_hash(effective_config);
  manifest.study.seed = options.seed;
  manifest.study.subjects = options.subjects;
  manifest.study.paradigms = options.paradigms;
  manifest.study.planned_trials = static_cast<int>(plan.size());
  manifest.study.commit = program_commit();
  manifest.shard = options.shard;
  for (int s = 0; s < options.subjects; ++s) {
    if (subject_in_shard(s, options.shard)) manifest.subjects.push_back(s);
  }
  for (const TrialSpec& spec : specs) manifest.trials.push_back(spec.trial);
  manifest.config_file = options.config;
  manifest.overrides = options.override_texts;
  manifest.config_text = effective_config;
  if (!write_study_manifest(options.out + "/study.json", manifest, &error)) {
    std::fprintf(stderr, "suture study: %s\n", error.c_str());
    return 1;
  }
  TrialsCsvFile csv;
  if (!csv.open(csv_path, &error)) {
    std::fprintf(stderr, "suture study: %s\n", error.c_str());
    return 1;
  }

  char shard_text[96] = "";
  if (options.shard.count > 1) {
    std::snprintf(shard_text, sizeof shard_text, ", shard %d/%d (%zu subjects, %zu trials)", options.shard.index,
                  options.shard.count, manifest.subjects.size(), specs.size());
  }
  std::printf("suture study: %d subjects x %zu paradigms, seed %llu, %s%s%s, %.0f Hz loop%s%s\n", options.subjects,
              options.paradigms.size(), options.seed, options.config.c_str(),
              options.overrides.empty() ? "" : " with --set", shard_text, setup.config.loop.rate_hz,
              options.realtime ? ", real time, live on " : "", live_url.c_str());
  print_bite(stdout, bite_inputs, bite);
  std::fflush(stdout);
  StudyRunOptions run;
  run.jobs = options.realtime ? 1 : options.jobs;
  run.log_path = options.log ? options.out + "/study.lcmlog" : "";
  run.live_url = live_url;
  run.stop_request = &g_stop_signal;
  std::vector<TrialResult> trials;
  double sim_time = 0.0;
  const double wall_start = monotonic_now_s();
  std::string csv_error;
  auto on_result = [&](const TrialResult& result) {
    sim_time += result.sim_time_s;
    trials.push_back(result);
    if (!csv.append(result, &csv_error)) return false;
    if (!options.quiet) {
      char entry[16] = " n/a";   // the needle never punctured
      if (result.insertion.entry_angle_rad >= 0.0) {
        std::snprintf(entry, sizeof entry, "%4.1f", result.insertion.entry_angle_rad * 180.0 / M_PI);
      }
      std::printf("  subject %2d/%d  %-16s  %6.2f s  f_nt %.3f N  path %.3f mm  entry %s deg  %s%s%s\n",
                  result.subject + 1, options.subjects, paradigm_name(result.paradigm), trial_time_s(result),
                  trial_fnt_mean_N(result), trial_path_rms_m(result) * 1e3, entry, result.success ? "ok" : "FAILED: ",
                  result.failure.c_str(),
                  result.needle_displaced || result.bad_selection
                      ? (result.needle_displaced ? "  [needle displaced]" : "  [bad selection]")
                      : "");
      std::fflush(stdout);
    }
    return true;
  };
  uint64_t log_events = 0;
  stop_on_signals();
  if (!run_study_trials(setup, specs, run, on_result, &log_events, &error)) {
    std::fprintf(stderr, "suture study: %s\n", !csv_error.empty() ? csv_error.c_str() : error.c_str());
    return 1;
  }
  if (!csv.close(&error)) {
    std::fprintf(stderr, "suture study: %s\n", error.c_str());
    return 1;
  }
  const double wall = monotonic_now_s() - wall_start;
  const int stop_signal = g_stop_signal.load();
  const StudyCompletion completion{static_cast<int>(trials.size()), static_cast<int>(specs.size())};
  const std::vector<ParadigmSummary> summary = summarize(trials, options.paradigms);
  StudyInfo info;
  info.subjects = static_cast<int>(manifest.subjects.size());
  info.seed = options.seed;
  info.paradigms = options.paradigms;
  info.completion = completion;
  info.sim_time_s = sim_time;
  info.wall_s = wall;
  info.bite_json = bite_json_text(bite_inputs, bite);
  int refused_trials = 0;
  for (const TrialResult& t : trials) {
    info.plausibility_refusals += t.plausibility_refusals;
    refused_trials += t.plausibility_refusals > 0;
  }
  if (!write_results_json(json_path, trials, info, &error)) {
    std::fprintf(stderr, "suture study: %s\n", error.c_str());
    return 1;
  }
  std::printf("\n");
  print_summary_table(stdout, summary, completion);
  std::printf("\n%zu trials, %.1f s simulated in %.2f s of wall time on %d thread%s (%.0fx real time)\n", trials.size(),
              sim_time, wall, run.jobs, run.jobs == 1 ? "" : "s", wall > 0 ? sim_time / wall : 0.0);
  std::printf("plausibility check: %llu refusals in %d of %zu trials\n",
              static_cast<unsigned long long>(info.plausibility_refusals), refused_trials, trials.size());
  std::printf("results: %s\ntrials:  %s\n", json_path.c_str(), csv_path.c_str());
  if (options.log) {
    std::printf("log:     %s (%llu messages)\n", run.log_path.c_str(), static_cast<unsigned long long>(log_events));
  }
  if (options.shard.count > 1) {
    std::printf("shard %d/%d of the study in %s/study.json: merge the %d folders with `suture study merge`\n",
                options.shard.index, options.shard.count, options.out.c_str(), options.shard.count);
  }
  if (stop_signal != 0) {
    std::fflush(stdout);
    std::fprintf(stderr,
                 "suture study: stopped by %s after %d of %d trials (the running ones finished); %s results in %s%s%s\n",
                 signal_name(stop_signal), completion.completed_trials, completion.planned_trials,
                 completion.partial() ? "partial" : "complete", json_path.c_str(),
                 options.log ? ", their log merged into " : "", options.log ? run.log_path.c_str() : "");
    return 128 + stop_signal;
  }
  return 0;
}

}  // namespace suture::app
