// The configuration module: every error kind (with its message naming the file and the key
// path), syntax error positions, defaults, relative paths, and docs/configuration.md == code.
#include "app/config_file.h"
#include "app/run_config.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

namespace suture {
namespace {

const char* const kLabel = "test.json";

// Four arms with only their required key: the smallest valid file, with `extra` sections.
std::string with_arms(const std::string& extra = "") {
  std::string arms =
      R"("arms": {"MTMR": {"urdf": "m.urdf"}, "MTML": {"urdf": "l.urdf"},)"
      R"( "PSM1": {"urdf": "p.urdf"}, "PSM2": {"urdf": "p.urdf"}})";
  return "{" + arms + (extra.empty() ? "" : ", " + extra) + "}";
}

bool parse(const std::string& text, RunConfig* out, ConfigErrors* errors,
           const char* base_dir = "/base") {
  return parse_config_text(text.c_str(), kLabel, base_dir, out, errors);
}

std::string all(const ConfigErrors& errors) {
  std::string s;
  for (const std::string& m : errors.messages) s += "  " + m + "\n";
  return s.empty() ? "  (no errors)\n" : s;
}

// Some message starts with `start` (file and key path) and contains `contains` (the expectation).
::testing::AssertionResult has_error(const ConfigErrors& errors, const std::string& start,
                                     const std::string& contains) {
  for (const std::string& m : errors.messages) {
    if (m.rfind(start, 0) == 0 && m.find(contains) != std::string::npos) {
      return ::testing::AssertionSuccess();
    }
  }
  return ::testing::AssertionFailure() << "no message starting with '" << start
                                       << "' and containing '" << contains << "' among:\n"
                                       << all(errors);
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string make_temp_dir() {
  char tmpl[] = "/tmp/suture_test_config_XXXXXX";
  const char* dir = mkdtemp(tmpl);
  return dir ? dir : "";
}

// ---------------------------------------------------------------------------------------------
// The shipped file and defaults.

TEST(Config, DefaultFileLoads) {
  RunConfig c;
  ConfigErrors errors;
  const std::string file = SUTURE_SOURCE_DIR "/config/default.json";
  ASSERT_TRUE(load_config(file.c_str(), &c, &errors)) << all(errors);
  EXPECT_TRUE(errors.empty());
  EXPECT_EQ(c.hal.backend, HalBackend::kSim);
  EXPECT_EQ(c.loop.rate_hz, 1000.0);
  EXPECT_STREQ(c.source_file, file.c_str());
  for (int i = 0; i < kArmCount; ++i) EXPECT_TRUE(c.arms[i].present) << arm_name(i);
  EXPECT_STREQ(c.arm(ArmId::kMTMR).urdf, SUTURE_SOURCE_DIR "/config/urdf/mtmr.urdf");
  EXPECT_STREQ(c.arm(ArmId::kMTML).urdf, SUTURE_SOURCE_DIR "/config/urdf/mtml.urdf");
  EXPECT_STREQ(c.arm(ArmId::kPSM1).urdf, SUTURE_SOURCE_DIR "/config/urdf/psm_lnd.urdf");
  EXPECT_STREQ(c.arm(ArmId::kPSM2).urdf, SUTURE_SOURCE_DIR "/config/urdf/psm_lnd.urdf");
  EXPECT_STREQ(c.arm(ArmId::kMTMR).tip_frame, "handle");
  EXPECT_STREQ(c.arm(ArmId::kPSM1).tip_frame, "tool_tip");
  EXPECT_EQ(c.arm(ArmId::kPSM1).base_position_m[0], 0.1);
  EXPECT_EQ(c.arm(ArmId::kPSM2).base_position_m[0], -0.1);
}

TEST(Config, DefaultsOfEveryOptionalKey) {
  RunConfig c;
  ConfigErrors errors;
  ASSERT_TRUE(parse(with_arms(), &c, &errors)) << all(errors);
  EXPECT_EQ(c.hal.backend, HalBackend::kSim);
  EXPECT_EQ(c.loop.rate_hz, 1000.0);
  EXPECT_EQ(c.loop.max_consecutive_overruns, 10);
  EXPECT_EQ(c.loop.realtime.priority, 80);
  EXPECT_EQ(c.loop.realtime.cpu, -1);
  EXPECT_FALSE(c.loop.realtime.enabled);
  EXPECT_TRUE(c.loop.realtime.lock_memory);
  for (int i = 0; i < kArmCount; ++i) {
    const ArmConfig& a = c.arms[i];
    EXPECT_TRUE(a.present);
    EXPECT_STREQ(a.tip_frame, arm_is_master(i) ? "handle" : "tool_tip") << arm_name(i);
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(a.base_position_m[j], 0.0);
      EXPECT_EQ(a.base_rpy_rad[j], 0.0);
    }
  }
  EXPECT_EQ(c.world.gravity_mps2[0], 0.0);
  EXPECT_EQ(c.world.gravity_mps2[1], 0.0);
  EXPECT_EQ(c.world.gravity_mps2[2], -9.81);
  EXPECT_EQ(c.sim.seed, 1);
  EXPECT_EQ(c.sim.substeps, 1);
  EXPECT_FALSE(c.sim.realtime);
}

// Generic over the table, so keys added later are covered: the table's defaults equal the
// struct's initializers.
TEST(Config, TableDefaultsEqualStructInitializers) {
  RunConfig parsed;
  ConfigErrors errors;
  ASSERT_TRUE(parse(with_arms(), &parsed, &errors)) << all(errors);
  RunConfig initial;
  const std::vector<ConfigSection> parsed_sections = run_config_sections(&parsed);
  const std::vector<ConfigSection> initial_sections = run_config_sections(&initial);
  for (const BoundConfigKey& bound : run_config_keys()) {
    const ConfigKey& k = *bound.key;
    if (!k.default_json) continue;
    const void* a = k.field(parsed_sections[bound.section].target);
    const void* b = k.field(initial_sections[bound.section].target);
    size_t size = 0;
    switch (k.type) {
      case ConfigType::kBool: size = sizeof(bool); break;
      case ConfigType::kInteger: size = sizeof(int); break;
      case ConfigType::kNumber: size = sizeof(double); break;
      case ConfigType::kEnum: size = sizeof(int32_t); break;
      case ConfigType::kNumberArray: size = sizeof(double) * k.array_length; break;
      case ConfigType::kString:
      case ConfigType::kPath:
        EXPECT_STREQ(static_cast<const char*>(a), static_cast<const char*>(b)) << bound.path;
        continue;
    }
    EXPECT_EQ(memcmp(a, b, size), 0) << bound.path << " default " << k.default_json;
  }
}

TEST(Config, AbsentArmNeedsNoUrdf) {
  RunConfig c;
  ConfigErrors errors;
  const std::string text = R"({"arms": {"MTMR": {"present": false}, "MTML": {"present": false},
      "PSM1": {"urdf": "psm.urdf"}, "PSM2": {"present": false, "urdf": "x.urdf"}}})";
  ASSERT_TRUE(parse(text, &c, &errors)) << all(errors);
  EXPECT_FALSE(c.arm(ArmId::kMTMR).present);
  EXPECT_STREQ(c.arm(ArmId::kMTMR).urdf, "");
  EXPECT_TRUE(c.arm(ArmId::kPSM1).present);
  EXPECT_FALSE(c.arm(ArmId::kPSM2).present);
  EXPECT_STREQ(c.arm(ArmId::kPSM2).urdf, "/base/x.urdf");
}

TEST(Config, ValuesAreStored) {
  RunConfig c;
  ConfigErrors errors;
  const std::string text = with_arms(
      R"("hal": {"backend": "socketcan"},
         "loop": {"rate_hz": 2000.5, "max_consecutive_overruns": 3,
                  "realtime": {"enabled": true, "priority": 90, "cpu": 3, "lock_memory": false}},
         "world": {"gravity_mps2": [0.1, -0.2, -9.8]},
         "sim": {"seed": 42, "substeps": 8, "realtime": true})");
  ASSERT_TRUE(parse(text, &c, &errors)) << all(errors);
  EXPECT_EQ(c.hal.backend, HalBackend::kSocketCan);
  EXPECT_EQ(c.loop.rate_hz, 2000.5);
  EXPECT_EQ(c.loop.max_consecutive_overruns, 3);
  EXPECT_TRUE(c.loop.realtime.enabled);
  EXPECT_EQ(c.loop.realtime.priority, 90);
  EXPECT_EQ(c.loop.realtime.cpu, 3);
  EXPECT_FALSE(c.loop.realtime.lock_memory);
  EXPECT_EQ(c.world.gravity_mps2[1], -0.2);
  EXPECT_EQ(c.sim.seed, 42);
  EXPECT_EQ(c.sim.substeps, 8);
  EXPECT_TRUE(c.sim.realtime);

  ASSERT_TRUE(parse(with_arms(R"("hal": {"backend": "fpga"})"), &c, &errors)) << all(errors);
  EXPECT_EQ(c.hal.backend, HalBackend::kFpga);
  EXPECT_STREQ(hal_backend_name(c.hal.backend), "fpga");
}

TEST(Config, RangeBoundsAreInclusive) {
  ConfigErrors errors;
  RunConfig c;
  EXPECT_TRUE(parse(with_arms(R"("loop": {"rate_hz": 50, "realtime": {"priority": 1, "cpu": -1}},
                                 "sim": {"seed": 0, "substeps": 1})"),
                    &c, &errors))
      << all(errors);
  EXPECT_TRUE(parse(with_arms(R"("loop": {"rate_hz": 5000, "max_consecutive_overruns": 1000,
                                          "realtime": {"priority": 99, "cpu": 255}},
                                 "sim": {"seed": 2147483647, "substeps": 100})"),
                    &c, &errors))
      << all(errors);
  EXPECT_EQ(c.sim.seed, 2147483647);
}

// ---------------------------------------------------------------------------------------------
// Error kinds. Every message: "<file>: <key path>: <what was expected>".

TEST(ConfigErrors, UnknownKeys) {
  ConfigErrors errors;
  RunConfig c;
  c.loop.rate_hz = 123.0;  // sentinel: untouched on failure
  const std::string text = with_arms(
      R"("hall": {}, "loop": {"rate": 10, "realtime": {"prio": 3}},
         "a/b~c": 1)");
  EXPECT_FALSE(parse(text, &c, &errors));
  EXPECT_EQ(c.loop.rate_hz, 123.0);
  EXPECT_EQ(errors.size(), 4u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /hall: unknown key",
                        "expected one of: hal, loop, arms, world, sim, assist, safety, study, lcm)"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/rate: unknown key",
                        "expected one of: rate_hz, max_consecutive_overruns, realtime"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/realtime/prio: unknown key",
                        "enabled, priority, cpu, lock_memory"));
  EXPECT_TRUE(has_error(errors, "test.json: /a~1b~0c: unknown key", "expected one of"));
}

TEST(ConfigErrors, UnknownArmName) {
  ConfigErrors errors;
  const std::string text =
      R"({"arms": {"MTMR": {"urdf": "m.urdf"}, "MTML": {"urdf": "l.urdf"},
          "PSM1": {"urdf": "p.urdf"}, "PSM2": {"urdf": "p.urdf"}, "PSM3": {"urdf": "p.urdf"},
          "PSM1 ": {}}})";
  EXPECT_FALSE(parse(text, nullptr, &errors));
  EXPECT_EQ(errors.size(), 2u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM3: unknown key",
                        "expected one of: MTMR, MTML, PSM1, PSM2"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM1 : unknown key", "MTMR, MTML, PSM1, PSM2"));
}

TEST(ConfigErrors, WrongTypes) {
  ConfigErrors errors;
  const std::string text =
      R"({"hal": {"backend": 2},
          "loop": {"rate_hz": "fast", "max_consecutive_overruns": 2.5,
                   "realtime": {"enabled": 1, "priority": null, "lock_memory": "true"}},
          "arms": {"MTMR": {"urdf": 7, "present": "yes"},
                   "MTML": {"urdf": "l.urdf", "tip_frame": ["handle"]},
                   "PSM1": {"urdf": "p.urdf", "base_position_m": {"x": 1}},
                   "PSM2": {"urdf": "p.urdf", "base_rpy_rad": [0, "0", true]}},
          "world": {"gravity_mps2": "down"},
          "sim": {"seed": 1e3, "substeps": true, "realtime": 0}})";
  EXPECT_FALSE(parse(text, nullptr, &errors));
  EXPECT_EQ(errors.size(), 16u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /hal/backend: ",
                        R"(expected one of "sim", "socketcan", "fpga", got number 2)"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/rate_hz: ",
                        R"(expected a number in [50, 5000] Hz, got string "fast")"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/max_consecutive_overruns: ",
                        "expected an integer in [1, 1000] ticks, got number 2.5"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/realtime/enabled: ",
                        "expected a boolean (true or false), got number 1"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/realtime/priority: ",
                        "expected an integer in [1, 99], got null"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/realtime/lock_memory: ",
                        R"(expected a boolean (true or false), got string "true")"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTMR/urdf: ", "expected a path string"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTMR/present: ", "expected a boolean"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTML/tip_frame: ",
                        "expected a string of 1 to 63 bytes, got an array of 1 element"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM1/base_position_m: ",
                        "expected an array of 3 numbers, each in [-100, 100] m, got an object"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM2/base_rpy_rad/1: ",
                        R"(expected a number, got string "0")"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM2/base_rpy_rad/2: ",
                        "expected a number, got boolean true"));
  EXPECT_TRUE(has_error(errors, "test.json: /world/gravity_mps2: ", "expected an array of 3 numbers"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/seed: ", "expected an integer"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/substeps: ", "expected an integer"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/realtime: ", "expected a boolean"));
  // A present arm whose urdf has the wrong type is not also reported as missing.
  for (const std::string& m : errors.messages) EXPECT_EQ(m.find("missing"), std::string::npos) << m;
}

TEST(ConfigErrors, SectionThatIsNotAnObject) {
  ConfigErrors errors;
  EXPECT_FALSE(parse(R"({"arms": [1, 2], "loop": 5})", nullptr, &errors));
  // One error each; the missing urdf keys below /arms are not reported on top.
  EXPECT_EQ(errors.size(), 2u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /arms: ",
                        "expected an object with keys among MTMR, MTML, PSM1, PSM2, got an array"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop: ", "expected an object"));

  errors = ConfigErrors();
  EXPECT_FALSE(parse("[1, 2, 3]", nullptr, &errors));
  ASSERT_EQ(errors.size(), 1u) << all(errors);
  EXPECT_EQ(errors.messages[0], "test.json: expected a JSON object at the top level, got an array of 3 elements");
}

TEST(ConfigErrors, OutOfRange) {
  ConfigErrors errors;
  const std::string text = with_arms(
      R"("loop": {"rate_hz": 20, "max_consecutive_overruns": 0,
                  "realtime": {"priority": 100, "cpu": -2}},
         "world": {"gravity_mps2": [0, 1000, -9.81]},
         "sim": {"seed": -1, "substeps": 101})");
  EXPECT_FALSE(parse(text, nullptr, &errors));
  EXPECT_EQ(errors.size(), 7u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /loop/rate_hz: ",
                        "20 is out of range: expected a number in [50, 5000] Hz"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/max_consecutive_overruns: ",
                        "0 is out of range: expected an integer in [1, 1000]"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/realtime/priority: ",
                        "100 is out of range: expected an integer in [1, 99]"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/realtime/cpu: ",
                        "-2 is out of range: expected an integer in [-1, 255]"));
  EXPECT_TRUE(has_error(errors, "test.json: /world/gravity_mps2/1: ",
                        "1000 is out of range: expected a number in [-100, 100] m/s^2"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/seed: ",
                        "-1 is out of range: expected an integer in [0, 2147483647]"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/substeps: ",
                        "101 is out of range: expected an integer in [1, 100]"));

  errors = ConfigErrors();
  EXPECT_FALSE(parse(with_arms(R"("loop": {"rate_hz": 5000.001}, "sim": {"seed": 4294967296})"),
                     nullptr, &errors));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/rate_hz: ", "5000.001 is out of range"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/seed: ", "4294967296 is out of range"));
}

TEST(ConfigErrors, EnumValueNotAllowed) {
  ConfigErrors errors;
  EXPECT_FALSE(parse(with_arms(R"("hal": {"backend": "SIM"})"), nullptr, &errors));
  ASSERT_EQ(errors.size(), 1u) << all(errors);
  EXPECT_EQ(errors.messages[0],
            R"(test.json: /hal/backend: expected one of "sim", "socketcan", "fpga", got string "SIM")");
}

TEST(ConfigErrors, ArrayOfWrongLength) {
  ConfigErrors errors;
  EXPECT_FALSE(parse(R"({"arms": {"MTMR": {"urdf": "m.urdf", "base_position_m": [1, 2]},
                         "MTML": {"urdf": "l.urdf", "base_rpy_rad": [0, 0, 0, 0]},
                         "PSM1": {"urdf": "p.urdf"}, "PSM2": {"urdf": "p.urdf"}}})",
                     nullptr, &errors));
  EXPECT_EQ(errors.size(), 2u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTMR/base_position_m: ",
                        "expected an array of 3 numbers, each in [-100, 100] m, got an array of 2 elements"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTML/base_rpy_rad: ",
                        "expected an array of 3 numbers, each in [-7, 7] rad, got an array of 4 elements"));
}

TEST(ConfigErrors, StringLength) {
  ConfigErrors errors;
  const std::string long_name(64, 'x');
  const std::string long_path(250, 'p');
  const std::string text =
      R"({"arms": {"MTMR": {"urdf": "m.urdf", "tip_frame": ""},
                   "MTML": {"urdf": "l.urdf", "tip_frame": ")" + long_name + R"("},
                   "PSM1": {"urdf": ")" + long_path + R"("},
                   "PSM2": {"urdf": ""}}})";
  EXPECT_FALSE(parse(text, nullptr, &errors, "/a/base/directory"));
  EXPECT_EQ(errors.size(), 4u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTMR/tip_frame: ",
                        "string of 0 bytes: expected a string of 1 to 63 bytes"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTML/tip_frame: ",
                        "string of 64 bytes: expected a string of 1 to 63 bytes"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM1/urdf: ",
                        "path is too long once resolved against /a/base/directory (268 bytes, at most 255)"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM2/urdf: ",
                        "string of 0 bytes: expected a path string of 1 to 255 bytes"));
}

TEST(ConfigErrors, MissingRequiredKeys) {
  ConfigErrors errors;
  EXPECT_FALSE(parse(R"({"arms": {"PSM1": {"urdf": "p.urdf"}, "PSM2": {"present": true}}})",
                     nullptr, &errors));
  EXPECT_EQ(errors.size(), 3u) << all(errors);
  for (const char* arm : {"MTMR", "MTML", "PSM2"}) {
    EXPECT_TRUE(has_error(errors, std::string("test.json: /arms/") + arm + "/urdf: ",
                          std::string("required key is missing (expected a path string of 1 to "
                                      "255 bytes; required when /arms/") +
                              arm + "/present is true)"));
  }
  // An empty file object: every arm is present by default, so every urdf is missing.
  errors = ConfigErrors();
  EXPECT_FALSE(parse("{}", nullptr, &errors));
  EXPECT_EQ(errors.size(), 4u) << all(errors);
}

TEST(ConfigErrors, DuplicateKey) {
  ConfigErrors errors;
  EXPECT_FALSE(parse(with_arms(R"("loop": {"rate_hz": 100, "realtime": {}, "rate_hz": 200})"),
                     nullptr, &errors));
  ASSERT_EQ(errors.size(), 1u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /loop/rate_hz: ", "duplicate key"));
}

TEST(ConfigErrors, AllErrorsReportedOneLineEach) {
  ConfigErrors errors;
  const std::string text =
      R"({"hal": {"backend": "can"}, "bogus": true,
          "loop": {"rate_hz": 1e5},
          "arms": {"MTMR": {}, "MTML": {"present": false}, "PSM1": {"urdf": 1},
                   "PSM2": {"urdf": "p.urdf"}, "ECM": {}},
          "sim": {"substeps": 0}})";
  EXPECT_FALSE(parse(text, nullptr, &errors));
  EXPECT_EQ(errors.size(), 7u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json: /hal/backend: ", "expected one of"));
  EXPECT_TRUE(has_error(errors, "test.json: /bogus: ", "unknown key"));
  EXPECT_TRUE(has_error(errors, "test.json: /loop/rate_hz: ", "100000.0 is out of range"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/MTMR/urdf: ", "required key is missing"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/PSM1/urdf: ", "expected a path string"));
  EXPECT_TRUE(has_error(errors, "test.json: /arms/ECM: ", "unknown key"));
  EXPECT_TRUE(has_error(errors, "test.json: /sim/substeps: ", "out of range"));
  // File order first (errors found while walking the file), then missing keys.
  EXPECT_EQ(errors.messages[0].rfind("test.json: /hal/backend", 0), 0u) << all(errors);
  EXPECT_EQ(errors.messages.back().rfind("test.json: /arms/MTMR/urdf", 0), 0u) << all(errors);
  for (const std::string& m : errors.messages) {
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_EQ(m.rfind("test.json: /", 0), 0u) << m;
  }
}

// ---------------------------------------------------------------------------------------------
// Syntax errors: file, line and column.

// The 1-based line and column of the first occurrence of `needle` in `text`.
std::string position_of(const std::string& text, const std::string& needle) {
  size_t at = text.find(needle);
  size_t line = 1, start = 0;
  for (size_t i = 0; i < at; ++i) {
    if (text[i] == '\n') {
      ++line;
      start = i + 1;
    }
  }
  return std::to_string(line) + ":" + std::to_string(at - start + 1);
}

TEST(ConfigSyntax, TrailingCommaNamesLineAndColumn) {
  ConfigErrors errors;
  const std::string text = "{\n  \"hal\": {\n    \"backend\": \"sim\",\n  }\n}\n";
  EXPECT_FALSE(parse(text, nullptr, &errors));
  ASSERT_EQ(errors.size(), 1u) << all(errors);
  EXPECT_EQ(position_of(text, "}"), "4:3");
  EXPECT_TRUE(has_error(errors, "test.json:4:3: JSON syntax error: ", "object key")) << all(errors);
}

TEST(ConfigSyntax, VariousErrorsPointAtTheOffendingCharacter) {
  // The position is that of the last character nlohmann read: the offending one, or the end of
  // the offending token.
  struct Case {
    std::string text;
    std::string expected_position;
    bool same_as_nlohmann;  // its own message counts a newline as column 0 of the next line
  };
  const Case cases[] = {
      {"{ x }", "1:3", true},
      {"{\"a\": 1,\n \"b\": tru }", "2:10", true},   // last read: "tru " -> at the space
      {"{\n\n   \"a\": [1, 2,, 3]}", "3:15", true},
      {"{\"a\": \"unterminated\n}", "1:20", false},  // the raw newline inside the string
      {"", "1:1", true},                              // empty file: unexpected end of input
      {"{\"a\": 1}\n  garbage", "2:3", true},
  };
  for (const Case& c : cases) {
    ConfigErrors errors;
    EXPECT_FALSE(parse(c.text, nullptr, &errors)) << c.text;
    ASSERT_EQ(errors.size(), 1u) << c.text << "\n" << all(errors);
    EXPECT_TRUE(has_error(errors, "test.json:" + c.expected_position + ": JSON syntax error: ", ""))
        << "text: " << c.text;
    // The same position nlohmann's own message gives (computed there from lines, here from the
    // byte offset).
    if (!c.same_as_nlohmann) continue;
    std::string theirs;
    try {
      nlohmann::json ignored = nlohmann::json::parse(c.text);
      (void)ignored;
    } catch (const nlohmann::json::parse_error& e) {
      theirs = e.what();
    }
    const std::string pos = c.expected_position;
    const std::string line = pos.substr(0, pos.find(':')), column = pos.substr(pos.find(':') + 1);
    EXPECT_NE(theirs.find("line " + line + ", column " + column), std::string::npos) << theirs;
  }
}

TEST(ConfigSyntax, NumberOverflowIsPositioned) {
  ConfigErrors errors;
  const std::string text = "{\n  \"loop\": {\"rate_hz\": 1e999}\n}";
  EXPECT_FALSE(parse(text, nullptr, &errors));
  ASSERT_EQ(errors.size(), 1u) << all(errors);
  EXPECT_TRUE(has_error(errors, "test.json:" + position_of(text, "1e999") + ": ", "1e999"));
}

TEST(ConfigSyntax, LoadConfigNamesTheFile) {
  const std::string dir = make_temp_dir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/broken.json";
  write_file(path, "{\n  \"hal\": {\"backend\": \"sim\"}\n  \"loop\": {}\n}\n");
  ConfigErrors errors;
  RunConfig c;
  EXPECT_FALSE(load_config(path.c_str(), &c, &errors));
  ASSERT_EQ(errors.size(), 1u) << all(errors);
  // Line 3 is `  "loop": {}` after a missing comma: the unexpected string ends at column 8.
  EXPECT_TRUE(has_error(errors, path + ":3:8: JSON syntax error: ", "unexpected string literal"));
  unlink(path.c_str());
  rmdir(dir.c_str());
}

// ---------------------------------------------------------------------------------------------
// Files and paths.

TEST(ConfigFiles, RelativePathsResolveAgainstTheConfigDirectory) {
  RunConfig c;
  ConfigErrors errors;
  const std::string text =
      R"({"arms": {"MTMR": {"urdf": "urdf/mtmr.urdf"}, "MTML": {"urdf": "/abs/mtml.urdf"},
                   "PSM1": {"urdf": "../p.urdf"}, "PSM2": {"urdf": "p2.urdf"}}})";
  ASSERT_TRUE(parse(text, &c, &errors, "/etc/suture")) << all(errors);
  EXPECT_STREQ(c.arm(ArmId::kMTMR).urdf, "/etc/suture/urdf/mtmr.urdf");
  EXPECT_STREQ(c.arm(ArmId::kMTML).urdf, "/abs/mtml.urdf");
  EXPECT_STREQ(c.arm(ArmId::kPSM1).urdf, "/etc/suture/../p.urdf");
  ASSERT_TRUE(parse(text, &c, &errors, "/etc/suture/")) << all(errors);
  EXPECT_STREQ(c.arm(ArmId::kPSM2).urdf, "/etc/suture/p2.urdf");
  ASSERT_TRUE(parse(text, &c, &errors, nullptr)) << all(errors);
  EXPECT_STREQ(c.arm(ArmId::kPSM2).urdf, "p2.urdf");

  // From a file: against its directory, and made absolute when the file's path is relative.
  const std::string dir = make_temp_dir();
  ASSERT_FALSE(dir.empty());
  write_file(dir + "/run.json", text);
  ASSERT_TRUE(load_config((dir + "/run.json").c_str(), &c, &errors)) << all(errors);
  EXPECT_EQ(std::string(c.arm(ArmId::kMTMR).urdf), dir + "/urdf/mtmr.urdf");
  EXPECT_EQ(std::string(c.arm(ArmId::kMTML).urdf), "/abs/mtml.urdf");

  char cwd[4096];
  ASSERT_NE(getcwd(cwd, sizeof cwd), nullptr);
  ASSERT_EQ(chdir(dir.c_str()), 0);
  char here[4096];
  ASSERT_NE(getcwd(here, sizeof here), nullptr);  // dir with symlinks resolved
  mkdir("sub", 0700);
  write_file("sub/run.json", text);
  const bool ok_plain = load_config("sub/run.json", &c, &errors);
  const std::string urdf_plain = c.arm(ArmId::kMTMR).urdf;
  write_file("top.json", text);
  const bool ok_top = load_config("top.json", &c, &errors);
  const std::string urdf_top = c.arm(ArmId::kPSM2).urdf;
  unlink("sub/run.json");
  rmdir("sub");
  unlink("top.json");
  ASSERT_EQ(chdir(cwd), 0);
  EXPECT_TRUE(ok_plain) << all(errors);
  EXPECT_TRUE(ok_top) << all(errors);
  EXPECT_EQ(urdf_plain, std::string(here) + "/sub/urdf/mtmr.urdf");
  EXPECT_EQ(urdf_top, std::string(here) + "/p2.urdf");
  unlink((dir + "/run.json").c_str());
  rmdir(dir.c_str());
}

TEST(ConfigFiles, MissingFile) {
  ConfigErrors errors;
  RunConfig c;
  EXPECT_FALSE(load_config("/nonexistent/dir/suture.json", &c, &errors));
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors.messages[0], "/nonexistent/dir/suture.json: cannot open: No such file or directory");
  errors = ConfigErrors();
  EXPECT_FALSE(load_config(nullptr, &c, &errors));
  EXPECT_EQ(errors.size(), 1u);
  EXPECT_FALSE(load_config("/tmp", &c, &errors));  // a directory
  EXPECT_EQ(errors.size(), 2u) << all(errors);
}

TEST(ConfigFiles, ErrorsFromAFileNameIt) {
  const std::string dir = make_temp_dir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/bad.json";
  write_file(path, R"({"arms": {"MTMR": {"urdf": "m.urdf"}}, "loop": {"rate_hz": 1}})");
  ConfigErrors errors;
  EXPECT_FALSE(load_config(path.c_str(), nullptr, &errors));
  EXPECT_EQ(errors.size(), 4u) << all(errors);
  EXPECT_TRUE(has_error(errors, path + ": /loop/rate_hz: ", "expected a number in [50, 5000] Hz"));
  EXPECT_TRUE(has_error(errors, path + ": /arms/PSM2/urdf: ", "required key is missing"));
  // Nothing to report into: still just false.
  EXPECT_FALSE(load_config(path.c_str(), nullptr, nullptr));
  unlink(path.c_str());
  rmdir(dir.c_str());
}

TEST(ConfigFiles, NeverThrowsOnGarbage) {
  const std::string base = read_file(SUTURE_SOURCE_DIR "/config/default.json");
  ASSERT_FALSE(base.empty());
  std::mt19937 rng(7);
  const char alphabet[] = "{}[]\",:0123456789.-eE truefalsnul\\/\n\xff\x01";
  int accepted = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string text = base;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const size_t at = rng() % text.size();
      switch (rng() % 3) {
        case 0: text.erase(at, 1 + rng() % 8); break;
        case 1: text.insert(at, 1, alphabet[rng() % (sizeof alphabet - 1)]); break;
        default: text[at] = alphabet[rng() % (sizeof alphabet - 1)]; break;
      }
      if (text.empty()) text = "{";
    }
    ConfigErrors errors;
    RunConfig c;
    bool ok = false;
    EXPECT_NO_THROW(ok = parse_config_text(text.c_str(), kLabel, "/base", &c, &errors));
    if (ok) {
      ++accepted;
      EXPECT_TRUE(errors.empty());
    } else {
      EXPECT_FALSE(errors.empty()) << text;
      for (const std::string& m : errors.messages) {
        EXPECT_EQ(m.rfind("test.json", 0), 0u) << m;
      }
    }
  }
  EXPECT_GT(accepted, 0);
}

// ---------------------------------------------------------------------------------------------
// The table and its documentation.

TEST(ConfigTable, IsConsistent) {
  const std::vector<BoundConfigKey> keys = run_config_keys();
  const int count = static_cast<int>(keys.size());
  ASSERT_GT(count, 0);
  std::set<std::string> paths;
  for (int i = 0; i < count; ++i) {
    const ConfigKey& k = *keys[i].key;
    const std::string p = keys[i].path;
    SCOPED_TRACE(p);
    EXPECT_EQ(p[0], '/');
    EXPECT_TRUE(paths.insert(p).second) << "duplicate path";
    EXPECT_NE(k.doc, nullptr);
    EXPECT_GT(strlen(k.doc), 0u);
    EXPECT_EQ(strchr(k.doc, '\n'), nullptr);
    EXPECT_NE(k.unit, nullptr);
    EXPECT_NE(k.field, nullptr);
    EXPECT_FALSE(k.required && k.required_if);
    if (k.required || k.required_if) {
      EXPECT_EQ(k.default_json, nullptr);
    }
    if (k.required_if) {
      int c = -1;
      for (int j = 0; j < count; ++j) {
        if (keys[j].path == keys[i].required_if) c = j;
      }
      ASSERT_GE(c, 0) << "required_if names no key";
      EXPECT_EQ(keys[c].key->type, ConfigType::kBool);
      EXPECT_EQ(keys[c].section, keys[i].section) << "required_if names a key of another section";
    }
    if (k.type == ConfigType::kInteger) {
      EXPECT_GE(k.min, -2147483648.0);
      EXPECT_LE(k.max, 2147483647.0);
    }
    if (k.type == ConfigType::kString || k.type == ConfigType::kPath) {
      EXPECT_GT(k.capacity, 1);
      EXPECT_LE(k.max, k.capacity - 1);
    }
    if (k.type == ConfigType::kEnum) {
      ASSERT_NE(k.enum_values, nullptr);
    }
    if (k.type == ConfigType::kNumberArray) {
      EXPECT_GT(k.array_length, 0);
      EXPECT_LE(k.array_length, kConfigMaxArrayLength);
    }
  }
  // No key is also a section (a leaf with children).
  for (const std::string& a : paths) {
    for (const std::string& b : paths) EXPECT_NE(b.rfind(a + "/", 0), 0u) << a << " vs " << b;
  }
}

TEST(ConfigTable, MarkdownListsEveryKey) {
  const std::string md = config_keys_markdown();
  EXPECT_EQ(md.rfind("| Key | Type | Default | Range | Unit | Description |\n", 0), 0u);
  for (const BoundConfigKey& k : run_config_keys()) {
    EXPECT_NE(md.find("| `" + k.path + "` |"), std::string::npos) << k.path;
  }
  EXPECT_NE(md.find("| `/loop/rate_hz` | number | `1000` | 50 .. 5000 | Hz |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("| `/arms/PSM1/urdf` | path | required if `/arms/PSM1/present` |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| `/hal/backend` | enum | `\"sim\"` | `\"sim\"`, `\"socketcan\"`, `\"fpga\"` |"),
            std::string::npos)
      << md;

  FILE* f = tmpfile();
  ASSERT_NE(f, nullptr);
  print_config_keys_markdown(f);
  rewind(f);
  std::string printed;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) printed.append(buf, n);
  fclose(f);
  EXPECT_EQ(printed, md);
}

// docs/configuration.md holds exactly the generated table between its markers. To regenerate:
//   SUTURE_UPDATE_DOCS=1 <build>/test/test_config --gtest_filter=ConfigTable.DocMatchesCode
TEST(ConfigTable, DocMatchesCode) {
  const std::string path = SUTURE_SOURCE_DIR "/docs/configuration.md";
  const std::string begin_marker = "<!-- keys:begin -->\n";
  const std::string end_marker = "<!-- keys:end -->";
  std::string doc = read_file(path);
  ASSERT_FALSE(doc.empty()) << "cannot read " << path;
  const size_t b = doc.find(begin_marker);
  ASSERT_NE(b, std::string::npos) << path << " has no " << begin_marker;
  const size_t start = b + begin_marker.size();
  const size_t e = doc.find(end_marker, start);
  ASSERT_NE(e, std::string::npos) << path << " has no " << end_marker;
  const std::string expected = config_keys_markdown();
  const std::string actual = doc.substr(start, e - start);
  const char* update = getenv("SUTURE_UPDATE_DOCS");
  if (update && *update == '1' && actual != expected) {
    write_file(path, doc.substr(0, start) + expected + doc.substr(e));
    doc = read_file(path);
    EXPECT_EQ(doc.substr(start, expected.size()), expected);
    return;
  }
  EXPECT_EQ(actual, expected)
      << path << " is out of date with the key table in core/config/config_keys.cpp; regenerate with\n"
      << "  SUTURE_UPDATE_DOCS=1 <build>/test/test_config --gtest_filter=ConfigTable.DocMatchesCode";
}

}  // namespace
}  // namespace suture
