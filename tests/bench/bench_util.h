#pragma once
// Timing helpers and the BENCH line format of DEVELOPERS.md:
//   BENCH <name> <value> <unit> target <value>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace stal3d::bench {

struct Figure {
  std::string name;
  double value = 0;
  std::string unit;
  double target = 0;
};

// Runs `f` `warmup` times, then `runs` timed times; returns the median in milliseconds.
template <typename F>
double median_ms(F&& f, int runs = 21, int warmup = 3) {
  for (int i = 0; i < warmup; ++i) f();
  std::vector<double> t(runs);
  for (int i = 0; i < runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    f();
    t[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  std::nth_element(t.begin(), t.begin() + runs / 2, t.end());
  return t[runs / 2];
}

// A/B timing on a machine whose speed drifts (steal time on a shared host): `a` and `b` run
// alternately, `warmup` times each, then `runs` timed times each; returns both medians in ms.
template <typename A, typename B>
std::pair<double, double> paired_median_ms(A&& a, B&& b, int runs = 5, int warmup = 1) {
  for (int i = 0; i < warmup; ++i) {
    a();
    b();
  }
  std::vector<double> ta(runs), tb(runs);
  for (int i = 0; i < runs; ++i) {
    auto start = std::chrono::steady_clock::now();
    a();
    ta[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    start = std::chrono::steady_clock::now();
    b();
    tb[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  std::nth_element(ta.begin(), ta.begin() + runs / 2, ta.end());
  std::nth_element(tb.begin(), tb.begin() + runs / 2, tb.end());
  return {ta[runs / 2], tb[runs / 2]};
}

class Report {
 public:
  void add(const std::string& name, double value, const std::string& unit, double target) {
    figures_.push_back({name, value, unit, target});
    std::printf("BENCH %s %.6g %s target %.6g\n", name.c_str(), value, unit.c_str(), target);
    std::fflush(stdout);
  }
  const std::vector<Figure>& figures() const { return figures_; }

 private:
  std::vector<Figure> figures_;
};

}  // namespace stal3d::bench
