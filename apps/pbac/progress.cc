#include "apps/pbac/progress.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <fmt/format.h>

namespace pbac::app {

const char* ProgressPhaseName(ProgressPhase phase) {
  switch (phase) {
    case ProgressPhase::kWarmup: return "warm-up";
    case ProgressPhase::kLearning: return "learning";
    case ProgressPhase::kEvaluation: return "evaluation";
  }
  return "?";
}

std::string FormatEta(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--";
  constexpr int64_t kMaxSeconds = int64_t{1000} * 3600;  // from 1000 h on: ">999 h"
  if (seconds >= static_cast<double>(kMaxSeconds)) return ">999 h";
  const int64_t s = std::llround(seconds);  // < 3.6e6: no overflow
  if (s >= kMaxSeconds) return ">999 h";
  return fmt::format("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60);
}

// ---- ProgressMeter -------------------------------------------------------------------------

ProgressMeter::ProgressMeter(const Options& options) : o_(options) {
  o_.total_steps = std::max<int64_t>(o_.total_steps, 1);
  o_.warmup_steps = std::max<int64_t>(o_.warmup_steps, 0);
  o_.eval_every = std::max<int64_t>(o_.eval_every, 0);
  if (!(o_.window_s > 0)) o_.window_s = 20;
  if (!(o_.min_span_s >= 0)) o_.min_span_s = 1;
}

ProgressPhase ProgressMeter::StepPhase(int64_t step) const {
  return step < o_.warmup_steps ? ProgressPhase::kWarmup : ProgressPhase::kLearning;
}

ProgressPhase ProgressMeter::phase() const {
  return in_eval_ ? ProgressPhase::kEvaluation : StepPhase(step_);
}

void ProgressMeter::Sample(double now_s, int64_t step) {
  step_ = std::max<int64_t>(step, 0);
  if (in_eval_) return;  // no env steps while evaluating
  Point p{StepClock(now_s), step_};
  if (has_sample_) p.t = std::max(p.t, latest_.t);  // rounding after a pause; a clock gone back
  const ProgressPhase phase = StepPhase(step_);
  if (!has_sample_ || phase != window_phase_ || p.step < latest_.step) {
    // A new phase (or a count that went back): its rate starts from here.
    window_.clear();
    window_.push_back(p);
    window_phase_ = phase;
    latest_ = p;
    has_sample_ = true;
    return;
  }
  latest_ = p;
  // Thinned: a sample per 1/64 of the window is enough (callers report every update).
  if (p.t - window_.back().t >= o_.window_s / 64) window_.push_back(p);
  // The oldest sample kept is the newest one at least window_s old: the rate spans the window.
  while (window_.size() >= 2 && window_[1].t <= p.t - o_.window_s) window_.pop_front();
}

void ProgressMeter::BeginEvaluation(double now_s, int64_t step) {
  if (in_eval_) return;
  Sample(now_s, step);
  in_eval_ = true;
  eval_start_s_ = now_s;
}

void ProgressMeter::EndEvaluation(double now_s, int64_t step, double mean_return) {
  if (in_eval_) {
    const double seconds = std::max(0.0, now_s - eval_start_s_);
    paused_s_ += seconds;
    eval_seconds_ += seconds;
    ++evals_timed_;
    in_eval_ = false;
  }
  last_eval_ = mean_return;
  Sample(now_s, step);
}

std::optional<double> ProgressMeter::StepsPerSecond() const {
  if (!has_sample_ || window_.empty()) return std::nullopt;
  const Point& base = window_.front();
  const double dt = latest_.t - base.t;
  const int64_t ds = latest_.step - base.step;
  if (!(dt >= o_.min_span_s) || dt <= 0 || ds <= 0) return std::nullopt;
  return static_cast<double>(ds) / dt;
}

std::optional<double> ProgressMeter::EtaSeconds() const {
  if (!has_sample_ || window_phase_ != ProgressPhase::kLearning) return std::nullopt;
  const std::optional<double> rate = StepsPerSecond();
  if (!rate) return std::nullopt;
  const int64_t total = o_.total_steps;
  const int64_t left = step_ >= total ? 0 : total - step_;  // no overflow: 0 <= step_ < total
  double eta = static_cast<double>(left) / *rate;
  if (o_.eval_every > 0 && evals_timed_ > 0) {
    // Evaluations after crossing each multiple of eval_every below the total, and the final one.
    int64_t evals = in_eval_ ? 0 : 1;
    if (step_ < total) evals = (total - 1) / o_.eval_every - step_ / o_.eval_every + 1;
    eta += static_cast<double>(std::max<int64_t>(evals, 0)) * eval_seconds_ /
           static_cast<double>(evals_timed_);
  }
  return eta;
}

std::string ProgressMeter::RateText() const {
  const std::optional<double> rate = StepsPerSecond();
  if (!rate) return "--";
  return *rate >= 10 ? fmt::format("{:.0f}", *rate) : fmt::format("{:.2g}", *rate);
}

std::string ProgressMeter::Tail() const {
  return last_eval_ ? fmt::format("last eval {:.1f}", *last_eval_) : "";
}

namespace {

double Fraction(int64_t step, int64_t total) {
  return std::clamp(static_cast<double>(step) / static_cast<double>(total), 0.0, 1.0);
}

}  // namespace

std::string ProgressMeter::Line() const {
  const std::optional<double> eta = EtaSeconds();
  const std::string tail = Tail();
  // 100% only at the end (a double rounds INT64_MAX - 1 of INT64_MAX to 1).
  const double percent = step_ >= o_.total_steps
                             ? 100.0
                             : std::min(99.0, std::floor(100 * Fraction(step_, o_.total_steps)));
  return fmt::format("step {}/{} ({:.0f}%), {} steps/s, {}, ETA {}{}{}", step_, o_.total_steps,
                     percent, RateText(),
                     ProgressPhaseName(phase()), eta ? FormatEta(*eta) : "--",
                     tail.empty() ? "" : ", ", tail);
}

std::string ProgressMeter::Bar(int width) const {
  width = std::clamp(width, 1, 200);
  const int filled =
      std::clamp(static_cast<int>(Fraction(step_, o_.total_steps) * width), 0, width);
  const std::optional<double> eta = EtaSeconds();
  const std::string tail = Tail();
  return fmt::format("[{}{}] {}/{} steps  {}  {} steps/s  ETA {}{}{}", std::string(filled, '#'),
                     std::string(width - filled, '.'), step_, o_.total_steps,
                     ProgressPhaseName(phase()), RateText(), eta ? FormatEta(*eta) : "--",
                     tail.empty() ? "" : "  ", tail);
}

// ---- ProgressSink ----------------------------------------------------------------------------

ProgressSink::Io ProgressSink::Io::Stderr() {
  Io io;
  io.terminal = isatty(STDERR_FILENO) != 0;
  io.now_s = [] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  };
  io.write = [](const std::string& text) {
    std::fputs(text.c_str(), stderr);
    std::fflush(stderr);
  };
  return io;
}

ProgressSink::ProgressSink(const ProgressMeter::Options& options, bool enabled,
                           double line_every_s, Io io)
    : meter_(options), enabled_(enabled), line_every_s_(line_every_s), io_(std::move(io)) {
  if (enabled_) last_draw_ = io_.now_s();
}

void ProgressSink::OnEpisode(const train::EpisodeRecord& e) {
  if (!enabled_) return;
  const double now = io_.now_s();
  meter_.Sample(now, e.global_step);
  Draw(now, false);
}

void ProgressSink::OnUpdate(int64_t step, int64_t, std::span<const agents::Metric>) {
  if (!enabled_) return;
  const double now = io_.now_s();
  meter_.Sample(now, step);
  Draw(now, false);
}

void ProgressSink::OnEvalStart(int64_t step) {
  if (!enabled_) return;
  const double now = io_.now_s();
  meter_.BeginEvaluation(now, step);
  Draw(now, true);
}

void ProgressSink::OnEval(const train::EvalRecord& e) {
  if (!enabled_) return;
  const double now = io_.now_s();
  meter_.EndEvaluation(now, e.global_step, e.mean_return());
  Draw(now, true);
}

void ProgressSink::Finish() {
  if (enabled_ && io_.terminal && drawn_) io_.write("\n");
}

void ProgressSink::Draw(double now, bool force) {
  if (io_.terminal) {
    if (!force && drawn_ && now - last_draw_ < 0.2) return;  // at most 5 redraws a second
    io_.write(fmt::format("\r{}\x1b[K", meter_.Bar()));  // \x1b[K: erase what a longer bar left
  } else {
    if (!force && now - last_draw_ < line_every_s_) return;
    io_.write(fmt::format("{}\n", meter_.Line()));
  }
  last_draw_ = now;
  drawn_ = true;
}

}  // namespace pbac::app
