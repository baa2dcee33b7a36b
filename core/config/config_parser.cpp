// The configuration parser: validates JSON text against the rows of the sections it is given and
// fills their structs, reporting every error (config_table.h). Start-up only. No exception
// leaves this file.
#include "core/config/config_table.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "core/config/config_key_rows.h"
#include "core/config/config_messages.h"

namespace suture {

namespace {

// Not ordered_json: its objects insert by linear search, quadratic in a file of many keys. The
// parser records each object's key order itself, so errors still come out in file order.
using Json = nlohmann::json;
using namespace config_text;
using config_rows::kIntMax;
using config_rows::kIntMin;

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

// The sections' rows by full path, and every section ("" = root) with the distinct names one
// level below it in table order, built once per parse: a file's every key is looked up, so a
// scan of the table per key would cost keys x table.
struct KeyIndex {
  std::vector<BoundConfigKey> keys;
  std::unordered_map<std::string, int> index_of_path;
  std::unordered_map<std::string, std::vector<std::string>> children_of_section;
};

KeyIndex build_key_index(const ConfigSection* sections, int count) {
  KeyIndex index;
  index.keys = config_section_keys(sections, count);
  for (size_t i = 0; i < index.keys.size(); ++i) {
    const std::string& path = index.keys[i].path;
    index.index_of_path.emplace(path, static_cast<int>(i));
    for (size_t slash = path.find('/'); slash != std::string::npos;) {
      size_t next = path.find('/', slash + 1);
      std::vector<std::string>& names = index.children_of_section[path.substr(0, slash)];
      std::string name = path.substr(slash + 1, next == std::string::npos ? std::string::npos
                                                                           : next - slash - 1);
      if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
      slash = next;
    }
  }
  return index;
}

// One section's struct while the file is read: default-constructed, copied to the target only
// when the whole file is valid.
struct SectionStorage {
  std::unique_ptr<std::max_align_t[]> bytes;
  void* data() const { return bytes.get(); }
};

class Parser {
 public:
  Parser(const char* label, const char* base_dir, const ConfigSection* sections, int section_count,
         ConfigErrors* errors)
      : label_(label ? label : "<config>"),
        base_dir_(base_dir ? base_dir : ""),
        errors_(errors),
        sections_(sections),
        section_count_(section_count),
        index_(build_key_index(sections, section_count)),
        seen_(index_.keys.size(), false),
        bad_(index_.keys.size(), false) {
    for (int i = 0; i < section_count; ++i) {
      const size_t words = (sections[i].size + sizeof(std::max_align_t) - 1) / sizeof(std::max_align_t);
      SectionStorage storage{std::make_unique<std::max_align_t[]>(words > 0 ? words : 1)};
      sections[i].reset(storage.data());
      storage_.push_back(std::move(storage));
    }
  }

  bool run(const char* text) {
    Json doc;
    if (!parse_json(text, &doc)) return false;
    if (!doc.is_object()) {
      error_plain("expected a JSON object at the top level, " + got(doc));
      return false;
    }
    walk(doc, "");
    summarize(Kind::kUnknown);
    apply_defaults();
    summarize(Kind::kValue);
    check_required();
    summarize(Kind::kMissing);
    if (error_count_ > 0) return false;
    for (int i = 0; i < section_count_; ++i) {
      if (sections_[i].target) sections_[i].assign(sections_[i].target, storage_[i].data());
    }
    return true;
  }

  int error_count() const { return error_count_; }

 private:
  // Each kind of per-key message is listed up to kConfigMessagesPerKind times, then summed up
  // in one line, so thousands of bad keys neither flood the terminal nor hide the other kinds.
  enum class Kind { kDuplicate, kUnknown, kValue, kMissing, kCount };

  void error_plain(const std::string& what) {
    ++error_count_;
    if (errors_) errors_->add(label_ + ": " + what);
  }
  void error(const std::string& pointer, const std::string& what, Kind kind = Kind::kValue) {
    int& count = count_of_kind_[static_cast<int>(kind)];
    ++count;
    if (count > kConfigMessagesPerKind) {
      ++error_count_;
      return;
    }
    error_plain(pointer + ": " + what);
  }
  void summarize(Kind kind) {
    static const char* const kNouns[] = {"duplicate keys", "unknown keys", "invalid values",
                                         "missing keys"};
    const int count = count_of_kind_[static_cast<int>(kind)];
    if (count <= kConfigMessagesPerKind || !errors_) return;
    errors_->add(label_ + ": ... and " + std::to_string(count - kConfigMessagesPerKind) +
                 " more " + kNouns[static_cast<int>(kind)] + " (" + std::to_string(count) +
                 " in all)");
  }
  // "file:line:column: what", the compiler convention editors understand.
  void error_at(size_t line, size_t column, const std::string& what) {
    ++error_count_;
    if (errors_) {
      errors_->add(label_ + ":" + std::to_string(line) + ":" + std::to_string(column) + ": " + what);
    }
  }

  // Parses with a callback that reports duplicate keys (JSON lets the last silently win) and
  // records each object's keys in file order for walk().
  bool parse_json(const char* text, Json* doc) {
    struct Frame {
      bool is_object;
      std::unordered_set<std::string> keys;
      std::vector<std::string> key_order;  // the first occurrence of each key
      std::string current;  // the reference token of the element being read
      int next_index;
    };
    std::vector<Frame> stack;
    std::vector<std::string> duplicates;
    auto begin_element = [&stack]() {
      if (!stack.empty() && !stack.back().is_object) {
        stack.back().current = std::to_string(stack.back().next_index++);
      }
    };
    Json::parser_callback_t callback = [&](int, Json::parse_event_t event, Json& parsed) {
      switch (event) {
        case Json::parse_event_t::object_start:
        case Json::parse_event_t::array_start:
          begin_element();
          stack.push_back(Frame{event == Json::parse_event_t::object_start, {}, {}, {}, 0});
          break;
        case Json::parse_event_t::object_end:
          if (!stack.empty()) {
            // A later object at the same pointer (a duplicate key) replaces it, as its value does.
            std::string pointer;
            for (size_t i = 0; i + 1 < stack.size(); ++i) pointer += "/" + stack[i].current;
            key_order_[pointer] = std::move(stack.back().key_order);
            stack.pop_back();
          }
          break;
        case Json::parse_event_t::array_end:
          if (!stack.empty()) stack.pop_back();
          break;
        case Json::parse_event_t::key:
          if (!stack.empty() && parsed.is_string()) {
            const std::string& key = parsed.get_ref<const std::string&>();
            Frame& top = stack.back();
            top.current = escape_token(key);
            if (!top.keys.insert(key).second) {
              std::string pointer;
              for (const Frame& f : stack) pointer += "/" + f.current;
              duplicates.push_back(pointer);
            } else {
              top.key_order.push_back(key);
            }
          }
          break;
        case Json::parse_event_t::value:
          begin_element();
          break;
      }
      return true;
    };
    try {
      *doc = Json::parse(text, text + strlen(text), callback, /*allow_exceptions=*/true,
                         /*ignore_comments=*/false);
    } catch (const Json::parse_error& e) {
      // e.byte counts the characters read, the offending one included.
      size_t line = 0, column = 0;
      line_column(text, e.byte > 0 ? e.byte - 1 : 0, &line, &column);
      error_at(line, column, "JSON syntax error: " + strip_nlohmann_prefix(e.what()));
      return false;
    } catch (const Json::exception& e) {
      // e.g. out_of_range.406 "number overflow parsing '1e999'": no offset; find the token.
      std::string what = "JSON error: " + strip_nlohmann_prefix(e.what());
      size_t q = what.find("parsing '");
      if (q != std::string::npos) {
        std::string token = what.substr(q + 9);
        token = token.substr(0, token.find('\''));
        const char* hit = token.empty() ? nullptr : strstr(text, token.c_str());
        if (hit) {
          size_t line = 0, column = 0;
          line_column(text, static_cast<size_t>(hit - text), &line, &column);
          error_at(line, column, what);
          return false;
        }
      }
      error_plain(what);
      return false;
    }
    for (const std::string& pointer : duplicates) {
      error(pointer, "duplicate key (JSON would silently keep the last one)", Kind::kDuplicate);
    }
    summarize(Kind::kDuplicate);
    return true;
  }

  int key_count() const { return static_cast<int>(index_.keys.size()); }
  const ConfigKey& key(int i) const { return *index_.keys[static_cast<size_t>(i)].key; }
  const std::string& path_of(int i) const { return index_.keys[static_cast<size_t>(i)].path; }
  void* field_of(int i) const {
    return key(i).field(storage_[static_cast<size_t>(index_.keys[static_cast<size_t>(i)].section)].data());
  }
  int find_key(const std::string& path) const {
    auto it = index_.index_of_path.find(path);
    return it == index_.index_of_path.end() ? -1 : it->second;
  }
  // The distinct names one level below `pointer` ("" = root), in table order.
  const std::vector<std::string>& children_of(const std::string& pointer) const {
    static const std::vector<std::string> kNone;
    auto it = index_.children_of_section.find(pointer);
    return it == index_.children_of_section.end() ? kNone : it->second;
  }
  bool is_section(const std::string& pointer) const { return !children_of(pointer).empty(); }

  void walk(const Json& object, const std::string& pointer) {
    auto order = key_order_.find(pointer);
    if (order == key_order_.end()) return;
    for (const std::string& key : order->second) {
      auto member = object.find(key);
      if (member == object.end()) continue;
      const std::string child = pointer + "/" + escape_token(key);
      const Json& value = *member;
      int index = find_key(child);
      if (index >= 0) {
        seen_[index] = true;
        if (!apply(index, value, child, /*from_default=*/false)) bad_[index] = true;
      } else if (is_section(child)) {
        if (value.is_object()) {
          walk(value, child);
        } else {
          error(child, "expected an object with keys among " + join(children_of(child)) + ", " +
                           got(value));
          broken_.push_back(child);
        }
      } else {
        error(child, "unknown key (expected one of: " + join(children_of(pointer)) + ")",
              Kind::kUnknown);
      }
    }
  }

  bool under_broken_section(const std::string& path) const {
    for (const std::string& b : broken_) {
      if (starts_with(path, b + "/")) return true;
    }
    return false;
  }

  void apply_defaults() {
    for (int i = 0; i < key_count(); ++i) {
      const ConfigKey& k = key(i);
      if (seen_[i] || !k.default_json) continue;
      Json value;
      try {
        value = Json::parse(k.default_json);
      } catch (const Json::exception&) {
        error(path_of(i), std::string("internal error: the table's default is not JSON: ") +
                              k.default_json);
        continue;
      }
      if (!apply(i, value, path_of(i), /*from_default=*/true)) bad_[i] = true;
    }
  }

  void check_required() {
    for (int i = 0; i < key_count(); ++i) {
      const ConfigKey& k = key(i);
      const std::string& path = path_of(i);
      if (seen_[i] || under_broken_section(path)) continue;
      if (k.required) {
        error(path, "required key is missing (expected " + expectation(k) + ")", Kind::kMissing);
      } else if (k.required_if) {
        const std::string& condition = index_.keys[static_cast<size_t>(i)].required_if;
        int c = find_key(condition);
        if (c < 0 || key(c).type != ConfigType::kBool ||
            index_.keys[static_cast<size_t>(c)].section != index_.keys[static_cast<size_t>(i)].section) {
          error(path, "internal error: required_if names no bool key of its section: " + condition);
          continue;
        }
        if (bad_[c]) continue;  // already reported; its value is unknown
        if (*static_cast<bool*>(field_of(c))) {
          error(path,
                "required key is missing (expected " + expectation(k) + "; required when " +
                    condition + " is true)",
                Kind::kMissing);
        }
      }
    }
  }

  bool in_range(const ConfigKey& k, double x) const {
    if (!std::isnan(k.min) && x < k.min) return false;
    if (!std::isnan(k.max) && x > k.max) return false;
    return true;
  }

  // Validates `value` against `k` and stores it. Errors name `pointer`.
  bool apply(int index, const Json& value, const std::string& pointer, bool from_default) {
    const ConfigKey& k = key(index);
    const std::string prefix = from_default ? "internal error in the table's default: " : "";
    auto fail = [&](const std::string& what) {
      error(pointer, prefix + what);
      return false;
    };
    void* field = field_of(index);
    switch (k.type) {
      case ConfigType::kBool:
        if (!value.is_boolean()) return fail("expected " + expectation(k) + ", " + got(value));
        *static_cast<bool*>(field) = value.get<bool>();
        return true;

      case ConfigType::kInteger: {
        if (!value.is_number_integer()) {
          return fail("expected " + expectation(k) + ", " + got(value));
        }
        double x = value.get<double>();
        double lo = std::isnan(k.min) ? kIntMin : std::max(k.min, kIntMin);
        double hi = std::isnan(k.max) ? kIntMax : std::min(k.max, kIntMax);
        if (!in_range(k, x) || x < lo || x > hi) {
          return fail(value.dump() + " is out of range: expected " + expectation(k));
        }
        *static_cast<int*>(field) = static_cast<int>(x);
        return true;
      }

      case ConfigType::kNumber: {
        if (!value.is_number()) return fail("expected " + expectation(k) + ", " + got(value));
        double x = value.get<double>();
        if (!in_range(k, x)) {
          return fail(value.dump() + " is out of range: expected " + expectation(k));
        }
        *static_cast<double*>(field) = x;
        return true;
      }

      case ConfigType::kString:
      case ConfigType::kPath: {
        if (!value.is_string()) return fail("expected " + expectation(k) + ", " + got(value));
        std::string s = value.get<std::string>();
        if (s.find('\0') != std::string::npos) return fail("string contains a NUL character");
        double n = static_cast<double>(s.size());
        if (!in_range(k, n)) {
          return fail("string of " + std::to_string(s.size()) + " bytes: expected " +
                      expectation(k));
        }
        if (k.type == ConfigType::kPath && s[0] != '/' && !base_dir_.empty()) {
          s = base_dir_ + (base_dir_.back() == '/' ? "" : "/") + s;
          if (s.size() + 1 > static_cast<size_t>(k.capacity)) {
            return fail("path is too long once resolved against " + base_dir_ + " (" +
                        std::to_string(s.size()) + " bytes, at most " +
                        std::to_string(k.capacity - 1) + ")");
          }
        }
        if (s.size() + 1 > static_cast<size_t>(k.capacity)) {
          return fail("internal error: the field holds " + std::to_string(k.capacity - 1) +
                      " bytes");
        }
        memcpy(field, s.c_str(), s.size() + 1);
        return true;
      }

      case ConfigType::kEnum: {
        if (!value.is_string()) return fail("expected " + expectation(k) + ", " + got(value));
        const std::string& s = value.get_ref<const std::string&>();
        for (int32_t i = 0; k.enum_values[i]; ++i) {
          if (s == k.enum_values[i]) {
            memcpy(field, &i, sizeof i);
            return true;
          }
        }
        return fail("expected " + expectation(k) + ", " + got(value));
      }

      case ConfigType::kNumberArray: {
        if (!value.is_array() || value.size() != static_cast<size_t>(k.array_length)) {
          return fail("expected " + expectation(k) + ", " + got(value));
        }
        double x[kConfigMaxArrayLength];
        bool ok = true;
        for (int i = 0; i < k.array_length; ++i) {
          const Json& e = value[static_cast<size_t>(i)];
          const std::string element = pointer + "/" + std::to_string(i);
          if (!e.is_number()) {
            error(element, prefix + "expected a number, " + got(e));
            ok = false;
            continue;
          }
          x[i] = e.get<double>();
          if (!in_range(k, x[i])) {
            error(element, prefix + e.dump() + " is out of range: expected a number" +
                               range_text(k.min, k.max, k.unit));
            ok = false;
          }
        }
        if (!ok) return false;
        memcpy(field, x, sizeof(double) * static_cast<size_t>(k.array_length));
        return true;
      }
    }
    return fail("internal error: unknown key type");
  }

  std::string label_;
  std::string base_dir_;
  ConfigErrors* errors_;
  const ConfigSection* sections_;
  int section_count_;
  KeyIndex index_;
  std::vector<SectionStorage> storage_;
  std::vector<bool> seen_;
  std::vector<bool> bad_;
  std::vector<std::string> broken_;  // sections that were not objects
  // Each object's keys in file order, by JSON pointer ("" = the root).
  std::unordered_map<std::string, std::vector<std::string>> key_order_;
  int count_of_kind_[static_cast<int>(Kind::kCount)] = {};
  int error_count_ = 0;
};

}  // namespace

std::vector<BoundConfigKey> config_section_keys(const ConfigSection* sections, int count) {
  std::vector<BoundConfigKey> keys;
  for (int s = 0; s < count; ++s) {
    const std::string prefix = sections[s].prefix ? sections[s].prefix : "";
    for (int i = 0; i < sections[s].key_count; ++i) {
      const ConfigKey& k = sections[s].keys[i];
      keys.push_back(BoundConfigKey{prefix + k.path, k.required_if ? prefix + k.required_if : std::string(), &k, s});
    }
  }
  return keys;
}

bool parse_config_sections(const char* text, const char* file_label, const char* base_dir,
                           const ConfigSection* sections, int count, ConfigErrors* errors) {
  const char* label = file_label ? file_label : "<config>";
  try {
    if (!text) {
      if (errors) errors->add(std::string(label) + ": no text");
      return false;
    }
    Parser parser(label, base_dir, sections, count, errors);
    return parser.run(text);
  } catch (const std::exception& e) {
    try {
      if (errors) errors->add(std::string(label) + ": internal error: " + e.what());
    } catch (...) {
    }
  } catch (...) {
  }
  return false;
}

}  // namespace suture
