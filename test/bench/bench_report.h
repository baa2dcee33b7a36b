// Shared by the benchmarks: medians over batches and the JSON figure list every benchmark
// writes ({"name", "unit", "value", "reference", "reference_value", "ratio"}).
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace suture::bench {

struct Figure {
  std::string name;
  std::string unit;
  double value = 0.0;
  std::string reference;            // "" = none
  double reference_value = NAN;
  double ratio = NAN;               // value / reference_value
};

// noinline: inlined into a large main, GCC 12 reports a false -Wfree-nonheap-object on the copy.
__attribute__((noinline)) inline double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

__attribute__((noinline)) inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double index = p / 100.0 * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(index)), hi = static_cast<size_t>(std::ceil(index));
  return v[lo] + (v[hi] - v[lo]) * (index - static_cast<double>(lo));
}

inline double now_ns() {
  return static_cast<double>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}

inline void print_figures(const std::vector<Figure>& figures) {
  std::printf("%-34s %14s %-8s %-14s %14s %8s\n", "name", "value", "unit", "reference", "ref value", "ratio");
  for (const Figure& f : figures) {
    std::printf("%-34s %14.3f %-8s %-14s %14.3f %8.3f\n", f.name.c_str(), f.value, f.unit.c_str(),
                f.reference.empty() ? "-" : f.reference.c_str(), f.reference_value, f.ratio);
  }
}

inline std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

inline bool write_figures(const std::string& path, const std::vector<Figure>& figures) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "cannot write %s\n", path.c_str());
    return false;
  }
  std::fprintf(f, "[\n");
  for (size_t i = 0; i < figures.size(); ++i) {
    const Figure& x = figures[i];
    std::fprintf(f, "  {\"name\": \"%s\", \"unit\": \"%s\", \"value\": %s, \"reference\": %s%s%s, "
                 "\"reference_value\": %s, \"ratio\": %s}%s\n",
                 x.name.c_str(), x.unit.c_str(), json_number(x.value).c_str(), x.reference.empty() ? "" : "\"",
                 x.reference.empty() ? "null" : x.reference.c_str(), x.reference.empty() ? "" : "\"",
                 json_number(x.reference_value).c_str(), json_number(x.ratio).c_str(),
                 i + 1 < figures.size() ? "," : "");
  }
  std::fprintf(f, "]\n");
  std::fclose(f);
  std::printf("wrote %s\n", path.c_str());
  return true;
}

inline std::string out_dir_from_args(int argc, char** argv) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--out-dir") return argv[i + 1];
  }
  return "build/bench";
}

}  // namespace suture::bench
