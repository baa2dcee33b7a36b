// The configuration's table engine: key rows, the sections they are bound into, the parser and
// the Markdown generator. It knows no section of its own: the core's rows are in
// config_keys.cpp, each backend's, the LCM layer's and the real-time settings' next to their
// code (docs/ARCHITECTURE.md, "Where a new backend goes"), and app/run_config.cpp binds them all
// into one pass over one file.
//
// A section is (prefix, rows, struct): the rows' paths are JSON pointers below the prefix, each
// row names a field of the section's struct, and the struct's initialisers are the defaults
// (written once; the documentation prints them from a default-constructed struct).
//
// Errors are one line each, every one of them reported, never just the first:
//   run.json: /loop/rate_hz: 20 is out of range: expected a number in [50, 5000] Hz
//   run.json: /arms/PSM3: unknown key (expected one of: MTMR, MTML, PSM1, PSM2)
//   run.json: /arms/PSM1/urdf: required key is missing (expected a path string of 1 to 255
//             bytes; required when /arms/PSM1/present is true)
//   run.json:7:15: JSON syntax error: syntax error while parsing object key - ...
// Duplicate keys are errors too. A syntax error stops the parse, so it is reported alone.
// Parsing allocates: start-up only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <new>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace suture {

constexpr int kConfigMaxArrayLength = 16;

// ---------------------------------------------------------------------------------------------
// Errors: start-up only, allocation is fine. Messages are appended, one line each (no '\n').
struct ConfigErrors {
  std::vector<std::string> messages;

  bool empty() const { return messages.empty(); }
  size_t size() const { return messages.size(); }
  void add(std::string message) { messages.push_back(std::move(message)); }
  // Every message on its own line.
  void print(FILE* stream) const;
};

// Messages of one kind (duplicate keys, unknown keys, invalid values, missing keys) listed
// before the rest of that kind are summed up in one line "... and N more ...".
constexpr int kConfigMessagesPerKind = 20;

// ---------------------------------------------------------------------------------------------
// One row: a key of a section.
enum class ConfigType : uint8_t {
  kBool,
  kInteger,      // a JSON integer (no fraction, no exponent); the field is an int
  kNumber,       // any JSON number; the field is a double
  kString,       // the field is a char array
  kPath,         // a string naming a file; relative ones resolve against the config's directory
  kEnum,         // a string among enum_values; the field is a 32-bit enum, index = value
  kNumberArray,  // exactly array_length numbers; the field is double[array_length]
};

struct ConfigKey {
  const char* path;            // JSON pointer below the section's prefix, e.g. "/url" of "/lcm"
  ConfigType type;
  const char* default_json;    // the default as JSON text; null = the struct's (see required_*)
  bool required;               // must be present in the file
  const char* required_if;     // or: must be present when this bool key (same section) is true
  double min;                  // inclusive; NaN = unbounded. Strings: length in bytes.
  double max;                  //   Arrays: each element.
  int array_length;            // kNumberArray only
  const char* const* enum_values;  // kEnum only; null-terminated
  const char* unit;            // "" = none
  const char* doc;             // one line
  void* (*field)(void* section);  // where the value goes in the section's struct
  int capacity;                // kString/kPath: size of the char array, NUL included
};

// A section's rows, typed by the struct they fill (config_key_rows.h's BIND checks each field).
template <typename Section>
struct ConfigRows {
  const ConfigKey* keys;
  int count;
};

// Rows bound to the struct they fill. `target` receives the section only when the whole file
// is valid (null: validate only); `reset` default-constructs the struct (its defaults) in
// storage of `size` bytes; `assign` copies it to the target by the struct's own assignment (a
// target may be a base-class part of a larger struct, whose tail a memcpy could overwrite).
struct ConfigSection {
  const char* prefix;   // "" (the root) or a JSON pointer such as "/lcm", "/hal/fpga"
  const ConfigKey* keys;
  int key_count;
  void* target;
  size_t size;
  void (*reset)(void* storage);
  void (*assign)(void* target, const void* from);
};

template <typename Section>
ConfigSection bind_config_section(const char* prefix, ConfigRows<Section> rows, Section* target) {
  static_assert(std::is_trivially_copyable<Section>::value, "a section is plain data");
  return ConfigSection{prefix,
                       rows.keys,
                       rows.count,
                       target,
                       sizeof(Section),
                       [](void* storage) { new (storage) Section(); },
                       [](void* to, const void* from) { *static_cast<Section*>(to) = *static_cast<const Section*>(from); }};
}

// A row with its full path, as the file and the documentation name it.
struct BoundConfigKey {
  std::string path;         // prefix + row path
  std::string required_if;  // full path; "" = none
  const ConfigKey* key;
  int section;              // index into the sections
};

// Every row of the sections, in order (sections in the order given, rows in table order).
std::vector<BoundConfigKey> config_section_keys(const ConfigSection* sections, int count);

// Validates JSON text against the sections' rows and, only when it is valid, fills every
// section's target (the rest of it from the struct's defaults). `file_label` names the source in
// messages; `base_dir` is the directory relative paths resolve against (null or "" leaves them
// as written). On failure returns false, leaves the targets untouched and appends every error
// (see kConfigMessagesPerKind) to *errors (may be null). Never throws.
bool parse_config_sections(const char* text, const char* file_label, const char* base_dir,
                           const ConfigSection* sections, int count, ConfigErrors* errors);

// The sections' keys as the Markdown table of docs/configuration.md, followed by a newline;
// each row's default as the row writes it.
std::string config_sections_markdown(const ConfigSection* sections, int count);

}  // namespace suture
