// The progress bar in both modes, on a fake clock, written to a stringstream.
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

#include "stal3d/common/progress_bar.h"
#include "support.h"

namespace stal3d::test {
namespace {

std::vector<std::string> split_lines(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

size_t count(const std::string& s, char c) { return static_cast<size_t>(std::count(s.begin(), s.end(), c)); }

struct FakeClock {
  double now = 100;
  std::function<double()> fn() {
    return [this] { return now; };
  }
};

TEST(ProgressBar, PlainModeLogsEveryNStepsAndAtTheEnd) {
  FakeClock clock;
  std::ostringstream out;
  ProgressBarOptions o;
  o.log_every = 2;
  o.clock = clock.fn();
  {
    ProgressBar bar(5, "epoch 1", out, false, o);
    for (int64_t step = 1; step <= 5; ++step) {
      clock.now += 0.5;  // 2 it/s
      bar.update(step, {{"loss", 0.5 * step}, {"lr", 0.0015}});
    }
    EXPECT_NEAR(bar.rate(), 2.0, 1e-12);
    bar.finish();
    bar.finish();  // idempotent
  }
  const std::string text = out.str();
  EXPECT_EQ(count(text, '\r'), 0u);
  const auto lines = split_lines(text);
  ASSERT_EQ(lines.size(), 3u) << text;
  // Step 2: 40 %, 1 s elapsed, 3 steps left at 2 it/s -> ETA 1.5 s, shown rounded.
  EXPECT_EQ(lines[0], "epoch 1  40% 2/5 [2.00 it/s, elapsed 00:01, eta 00:02] loss 1.0000 lr 0.0015");
  EXPECT_NE(lines[1].find(" 80% 4/5 "), std::string::npos) << lines[1];
  EXPECT_NE(lines[1].find("loss 2.0000"), std::string::npos) << lines[1];
  // The last line: the whole run, 5 steps in 2.5 s, no ETA.
  EXPECT_EQ(lines[2], "epoch 1 100% 5/5 [2.00 it/s, elapsed 00:03] loss 2.5000 lr 0.0015");
}

TEST(ProgressBar, TtyModeRedrawsOneLine) {
  FakeClock clock;
  std::ostringstream out;
  ProgressBarOptions o;
  o.clock = clock.fn();
  o.bar_width = 10;
  o.min_redraw_seconds = 1.0;
  ProgressBar bar(4, "pretrain", out, true, o);
  for (int64_t step = 1; step <= 4; ++step) {
    clock.now += 0.6;  // redraws at steps 1, 3 (>= 1 s since the last) and 4 (the last step)
    bar.update(step, {{"loss", 1.25}});
  }
  bar.finish();
  const std::string text = out.str();
  EXPECT_EQ(count(text, '\n'), 1u);
  EXPECT_EQ(text.back(), '\n');
  EXPECT_EQ(count(text, '\r'), 4u) << text;
  EXPECT_NE(text.find("pretrain  25% |##........| 1/4"), std::string::npos) << text;
  EXPECT_EQ(text.find("2/4"), std::string::npos) << text;  // throttled
  EXPECT_NE(text.find(" 75% |#######...| 3/4"), std::string::npos) << text;
  EXPECT_NE(text.find("100% |##########| 4/4"), std::string::npos) << text;
  EXPECT_NE(text.find("loss 1.2500"), std::string::npos);
  EXPECT_NE(text.find("\x1b[K"), std::string::npos);  // clears what a longer line left behind
}

TEST(ProgressBar, RateIsSmoothed) {
  FakeClock clock;
  std::ostringstream out;
  ProgressBarOptions o;
  o.clock = clock.fn();
  o.smoothing = 0.5;
  ProgressBar bar(0, "", out, false, o);  // unknown total
  const double dts[] = {1.0, 0.25, 0.5, 2.0};
  double sec_per_step = 0;
  int64_t step = 0;
  for (double dt : dts) {
    clock.now += dt;
    step += 2;
    bar.update(step);
    // Exponential moving average of seconds per step, started at the first interval.
    sec_per_step = sec_per_step == 0 ? dt / 2 : 0.5 * (dt / 2) + 0.5 * sec_per_step;
    EXPECT_NEAR(bar.rate(), 1 / sec_per_step, 1e-12);
  }
  bar.finish();
  EXPECT_NE(out.str().find("8 [2.13 it/s, elapsed 00:04]"), std::string::npos) << out.str();  // 8 / 3.75 s
  STAL3D_EXPECT_THROWS_WITH(bar.update(3), "step went back from 8 to 3");
}

TEST(ProgressBar, DurationsAndTtyDetection) {
  EXPECT_EQ(format_duration(0), "00:00");
  EXPECT_EQ(format_duration(59.4), "00:59");
  EXPECT_EQ(format_duration(3599), "59:59");
  EXPECT_EQ(format_duration(3600 + 62), "1:01:02");
  EXPECT_EQ(format_duration(-1), "--:--");
  std::ostringstream s;
  EXPECT_FALSE(stream_is_tty(s));
}

}  // namespace
}  // namespace stal3d::test
