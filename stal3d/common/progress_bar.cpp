#include "stal3d/common/progress_bar.h"

#include <c10/util/Exception.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

namespace stal3d {
namespace {

double steady_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string format_value(double v) {
  char buf[32];
  const double a = std::fabs(v);
  if (a != 0 && (a < 1e-3 || a >= 1e5))
    std::snprintf(buf, sizeof buf, "%.3e", v);
  else
    std::snprintf(buf, sizeof buf, "%.4f", v);
  return buf;
}

}  // namespace

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const int64_t s = static_cast<int64_t>(std::llround(seconds));
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60), static_cast<long long>(s % 60));
  else
    std::snprintf(buf, sizeof buf, "%02lld:%02lld", static_cast<long long>(s / 60), static_cast<long long>(s % 60));
  return buf;
}

bool stream_is_tty(const std::ostream& out) {
  if (&out == &std::cout) return ::isatty(STDOUT_FILENO) == 1;
  if (&out == &std::cerr || &out == &std::clog) return ::isatty(STDERR_FILENO) == 1;
  return false;
}

ProgressBar::ProgressBar(int64_t total, std::string label, std::ostream& out, bool tty, ProgressBarOptions options)
    : total_(total), label_(std::move(label)), out_(out), tty_(tty), o_(std::move(options)) {
  TORCH_CHECK(o_.log_every >= 1, "ProgressBar: log_every must be >= 1, got ", o_.log_every);
  TORCH_CHECK(o_.smoothing > 0 && o_.smoothing <= 1, "ProgressBar: smoothing must lie in (0, 1], got ", o_.smoothing);
  if (!o_.clock) o_.clock = steady_seconds;
  start_ = last_time_ = o_.clock();
}

ProgressBar::ProgressBar(int64_t total, std::string label, std::ostream& out)
    : ProgressBar(total, std::move(label), out, stream_is_tty(out)) {}

ProgressBar::~ProgressBar() {
  // An unfinished bar (an exception unwinding) only ends its line, so the next message starts clean.
  if (tty_ && drawn_ && !finished_) out_ << '\n' << std::flush;
}

double ProgressBar::elapsed() const { return o_.clock() - start_; }

void ProgressBar::update(int64_t step, const ProgressTerms& terms) {
  TORCH_CHECK(step >= step_, "ProgressBar: step went back from ", step_, " to ", step);
  const double now = o_.clock();
  const double dt = now - last_time_;
  const int64_t dn = step - last_step_;
  // Smoothed seconds per step (exponential moving average over update intervals), as tqdm does.
  if (dn > 0 && dt > 0) {
    const double inst = dn / dt;
    rate_ = rate_ == 0 ? inst : 1.0 / (o_.smoothing * (dt / dn) + (1 - o_.smoothing) / rate_);
    last_time_ = now;
    last_step_ = step;
  }
  step_ = step;
  terms_ = terms;
  if (tty_) {
    const bool last = total_ > 0 && step_ >= total_;
    if (!last && now - last_draw_ < o_.min_redraw_seconds) return;
    last_draw_ = now;
    out_ << '\r' << line(false) << "\x1b[K" << std::flush;
    drawn_ = true;
  } else if (step_ / o_.log_every > last_logged_ / o_.log_every) {
    last_logged_ = step_;
    out_ << line(false) << '\n' << std::flush;
  }
}

void ProgressBar::finish() {
  if (finished_) return;
  finished_ = true;
  if (tty_)
    out_ << '\r' << line(true) << "\x1b[K\n" << std::flush;
  else
    out_ << line(true) << '\n' << std::flush;
}

std::string ProgressBar::line(bool final) const {
  std::ostringstream s;
  const double el = elapsed();
  s << label_;
  if (!label_.empty()) s << ' ';
  if (total_ > 0) {
    const double frac = std::min(1.0, static_cast<double>(step_) / total_);
    char pct[16];
    std::snprintf(pct, sizeof pct, "%3d%%", static_cast<int>(std::floor(frac * 100)));
    s << pct << ' ';
    if (tty_ && o_.bar_width > 0) {
      const int full = static_cast<int>(std::floor(frac * o_.bar_width));
      s << '|' << std::string(full, '#') << std::string(o_.bar_width - full, '.') << "| ";
    }
    s << step_ << '/' << total_;
  } else {
    s << step_;
  }
  // The final line reports the mean rate over the whole run, the others the smoothed one.
  const double rate = final ? (el > 0 ? step_ / el : 0.0) : rate_;
  char r[32];
  std::snprintf(r, sizeof r, "%.2f it/s", rate);
  s << " [" << r << ", elapsed " << format_duration(el);
  if (!final && total_ > 0) s << ", eta " << (rate > 0 ? format_duration((total_ - step_) / rate) : "--:--");
  s << ']';
  for (const auto& [name, value] : terms_) s << ' ' << name << ' ' << format_value(value);
  return s.str();
}

}  // namespace stal3d
