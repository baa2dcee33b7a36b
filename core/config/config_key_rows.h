// Building rows of a configuration section (config_table.h): one typed builder per ConfigType.
// BIND_IN(Section, T, member) names a member of the section's struct and checks at compile time
// that it has type T, so a row cannot write a double into an int. A rows file defines its own
// short BIND(T, member) over its section. Start-up only.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

#include "core/config/config_table.h"

namespace suture::config_rows {

constexpr double kUnbounded = std::numeric_limits<double>::quiet_NaN();
constexpr double kIntMin = static_cast<double>(std::numeric_limits<int>::min());
constexpr double kIntMax = static_cast<double>(std::numeric_limits<int>::max());

template <typename T>
struct Bind {
  void* (*field)(void*);
  int capacity;
};
#define BIND_IN(Section, T, member)                                  \
  ::suture::config_rows::Bind<T> {                                   \
    [](void* section) -> void* {                                     \
      std::add_pointer_t<T> typed = &static_cast<Section*>(section)->member; \
      return typed;                                                  \
    },                                                               \
        static_cast<int>(sizeof(T))                                  \
  }

inline ConfigKey make_key(const char* path, ConfigType type, const char* default_json, double min,
                   double max, const char* unit, const char* doc, void* (*field)(void*),
                   int capacity) {
  ConfigKey k{};
  k.path = path;
  k.type = type;
  k.default_json = default_json;
  k.required = false;
  k.required_if = nullptr;
  k.min = min;
  k.max = max;
  k.array_length = 0;
  k.enum_values = nullptr;
  k.unit = unit;
  k.doc = doc;
  k.field = field;
  k.capacity = capacity;
  return k;
}

inline ConfigKey bool_key(const char* path, Bind<bool> b, const char* def, const char* doc) {
  return make_key(path, ConfigType::kBool, def, kUnbounded, kUnbounded, "", doc, b.field, 0);
}
inline ConfigKey int_key(const char* path, Bind<int> b, const char* def, double min, double max,
                  const char* unit, const char* doc) {
  return make_key(path, ConfigType::kInteger, def, min, max, unit, doc, b.field, 0);
}
inline ConfigKey number_key(const char* path, Bind<double> b, const char* def, double min, double max,
                     const char* unit, const char* doc) {
  return make_key(path, ConfigType::kNumber, def, min, max, unit, doc, b.field, 0);
}
// min_length 1 rejects "", the default max is what the array holds.
template <int N>
inline ConfigKey string_key(const char* path, Bind<char[N]> b, const char* def, const char* doc) {
  return make_key(path, ConfigType::kString, def, 1, N - 1, "", doc, b.field, b.capacity);
}
template <int N>
inline ConfigKey path_key(const char* path, Bind<char[N]> b, const char* def, const char* doc) {
  return make_key(path, ConfigType::kPath, def, 1, N - 1, "", doc, b.field, b.capacity);
}
template <typename E>
inline ConfigKey enum_key(const char* path, Bind<E> b, const char* const* values, const char* def,
                   const char* doc) {
  static_assert(sizeof(E) == sizeof(int32_t), "enum fields are 32-bit");
  ConfigKey k = make_key(path, ConfigType::kEnum, def, kUnbounded, kUnbounded, "", doc, b.field, 0);
  k.enum_values = values;
  return k;
}
template <int N>
inline ConfigKey array_key(const char* path, Bind<double[N]> b, const char* def, double min, double max,
                    const char* unit, const char* doc) {
  static_assert(N <= kConfigMaxArrayLength, "raise kConfigMaxArrayLength");
  ConfigKey k = make_key(path, ConfigType::kNumberArray, def, min, max, unit, doc, b.field, 0);
  k.array_length = N;
  return k;
}
// Must be present in every file. (No key uses it yet; later sections will.)
inline ConfigKey required(ConfigKey k) {
  k.required = true;
  k.default_json = nullptr;
  return k;
}
// Required when the bool key `condition` is true; otherwise absent means the struct's zero.
inline ConfigKey required_if(ConfigKey k, const char* condition) {
  k.required_if = condition;
  k.default_json = nullptr;
  return k;
}

}  // namespace suture::config_rows
