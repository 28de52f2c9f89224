// `pbac train`'s progress display on stderr.
//
// ProgressMeter is the arithmetic, without a clock or a terminal (tests feed it samples): the
// phase (warm-up: the uniform-random steps before training.warmup_steps; learning; evaluation,
// while evaluation episodes run), env steps/s over a moving window of the current phase (the
// warm-up's rate never counts towards learning's), and the ETA from the learning rate plus the
// evaluations still to come. A rate or ETA not known yet prints as "--", never as 0.
//
// ProgressSink draws it: on a terminal a one-line bar redrawn at most 5 times a second;
// otherwise plain lines at each evaluation (when it starts and when it ends) and at least every
// `line_every_s` seconds while the run reports steps. The plain line starts
//   step N/M (P%), X steps/s, PHASE, ETA h:mm:ss[, last eval R]
// ("-- steps/s" and "ETA --" while unknown), which `pbac sweep` reads back (run::ReadLogTail).
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>

#include "agents/train/trainer.h"

namespace pbac::app {

enum class ProgressPhase { kWarmup, kLearning, kEvaluation };
const char* ProgressPhaseName(ProgressPhase phase);  // "warm-up", "learning", "evaluation"

// "0:00:07", "12:34:56"; ">999 h" from 1000 hours on; "--" for a negative or non-finite value.
std::string FormatEta(double seconds);

class ProgressMeter {
 public:
  struct Options {
    int64_t total_steps = 1;    // training.max_steps (any value up to INT64_MAX)
    int64_t warmup_steps = 0;   // training.warmup_steps: steps below it are warm-up
    int64_t eval_every = 0;     // training.eval_frequency (0: evaluations not counted in the ETA)
    double window_s = 20;       // the rate is that of about the last window_s seconds
    double min_span_s = 1;      // a rate needs samples this far apart (else: unknown)
  };
  explicit ProgressMeter(const Options& options);

  // The env step count at `now_s` (seconds, any monotonic origin, non-decreasing).
  void Sample(double now_s, int64_t step);
  // Evaluation episodes run from Begin to End: a pause of the step clock (its time is left out
  // of the rate and counted per evaluation in the ETA).
  void BeginEvaluation(double now_s, int64_t step);
  void EndEvaluation(double now_s, int64_t step, double mean_return);

  ProgressPhase phase() const;
  int64_t step() const { return step_; }
  // Env steps per second of the current warm-up or learning phase (also while an evaluation
  // pauses it) over the window; nullopt until known.
  std::optional<double> StepsPerSecond() const;
  // Seconds left: the learning phase's rate for the steps left, plus the evaluations left at
  // the mean duration of those measured; nullopt during warm-up or while the rate is unknown.
  std::optional<double> EtaSeconds() const;

  // "step 1025/100000 (1%), 4321 steps/s, learning, ETA 0:00:23, last eval -12.3"
  std::string Line() const;
  // "[###.....] 1025/100000 steps  learning  4321 steps/s  ETA 0:00:23  last eval -12.3"
  std::string Bar(int width = 30) const;

 private:
  struct Point {
    double t;  // step-clock seconds (evaluations left out)
    int64_t step;
  };
  ProgressPhase StepPhase(int64_t step) const;
  double StepClock(double now_s) const { return now_s - paused_s_; }
  std::string RateText() const;
  std::string Tail() const;  // ", last eval R" or ""

  Options o_;
  int64_t step_ = 0;
  bool has_sample_ = false;
  ProgressPhase window_phase_ = ProgressPhase::kWarmup;  // the phase of window_
  std::deque<Point> window_;  // thinned samples of window_phase_, oldest first
  Point latest_{0, 0};
  bool in_eval_ = false;
  double eval_start_s_ = 0, paused_s_ = 0;
  double eval_seconds_ = 0;
  int64_t evals_timed_ = 0;
  std::optional<double> last_eval_;
};

// The sink behind `pbac train`'s display. Io is where it draws and what time it is: stderr and
// the steady clock by default; tests pass their own.
class ProgressSink : public train::TrainSink {
 public:
  struct Io {
    bool terminal = false;
    std::function<double()> now_s;                    // monotonic seconds
    std::function<void(const std::string&)> write;    // text as is (lines end in '\n')
    static Io Stderr();
  };
  ProgressSink(const ProgressMeter::Options& options, bool enabled, double line_every_s,
               Io io = Io::Stderr());

  void OnEpisode(const train::EpisodeRecord& e) override;
  void OnUpdate(int64_t step, int64_t update, std::span<const agents::Metric> m) override;
  void OnEvalStart(int64_t step) override;
  void OnEval(const train::EvalRecord& e) override;
  // Ends the bar's line on a terminal.
  void Finish();

  const ProgressMeter& meter() const { return meter_; }

 private:
  void Draw(double now, bool force);

  ProgressMeter meter_;
  bool enabled_;
  double line_every_s_;
  Io io_;
  bool drawn_ = false;
  double last_draw_ = 0;
};

}  // namespace pbac::app
