#pragma once
// A training progress bar. On a terminal: one line redrawn in place with count/total, it/s, elapsed,
// ETA and the given terms. Elsewhere (log files, CI): one plain line every `log_every` steps and a
// last one at finish(), so logs stay readable.
//
//   ProgressBar bar(total_steps, "epoch 3", std::cerr);
//   for (...) bar.update(step + 1, {{"loss", loss}, {"lr", lr}});
//   bar.finish();

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace stal3d {

struct ProgressBarOptions {
  int64_t log_every = 50;          // plain mode: a line every N steps (and at the end)
  double min_redraw_seconds = 0.1;  // TTY mode: redraws at most this often (the last step always)
  double smoothing = 0.3;          // weight of the newest interval in the smoothed rate (0, 1]
  int bar_width = 20;              // TTY mode: width of the bar in characters (0: no bar)
  std::function<double()> clock;   // seconds; default: a steady clock (tests inject their own)
};

using ProgressTerms = std::vector<std::pair<std::string, double>>;

// Whether the stream writes to a terminal: std::cout / std::cerr / std::clog through isatty on their
// file descriptor; any other stream is not a terminal.
bool stream_is_tty(const std::ostream& out);

class ProgressBar {
 public:
  // total <= 0: unknown total (no percentage, bar or ETA).
  ProgressBar(int64_t total, std::string label, std::ostream& out, bool tty, ProgressBarOptions options = {});
  ProgressBar(int64_t total, std::string label, std::ostream& out);  // tty = stream_is_tty(out)
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  // `step` = steps done so far (1 after the first); it must not decrease.
  void update(int64_t step, const ProgressTerms& terms = {});
  // Final line (ends the TTY line); idempotent.
  void finish();

  double rate() const { return rate_; }  // smoothed steps per second (0 until measured)
  double elapsed() const;

 private:
  std::string line(bool final) const;

  int64_t total_;
  std::string label_;
  std::ostream& out_;
  bool tty_;
  ProgressBarOptions o_;
  double start_ = 0, last_time_ = 0, last_draw_ = -1e300;
  int64_t step_ = 0, last_step_ = 0, last_logged_ = 0;
  double rate_ = 0;
  ProgressTerms terms_;
  bool finished_ = false, drawn_ = false;
};

// "mm:ss" below an hour, "h:mm:ss" above.
std::string format_duration(double seconds);

}  // namespace stal3d
