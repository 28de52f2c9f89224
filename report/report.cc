#include "report/report.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <span>

#include <fmt/format.h>

#include "agents/train/statistics.h"
#include "core/error.h"
#include "plot/plot.h"
#include "report/diagnostics.h"
#include "report/statistics.h"

namespace pbac::report {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kConfidence = 0.95;
constexpr double kSignificance = 0.05;

// A group: the seeds of one configuration on one task.
struct Group {
  std::string env, algo, label;
  Json group_config;
  std::vector<const RunData*> runs;  // by seed
  std::vector<int64_t> seeds;
  std::vector<double> finals, aulcs;
};

// Numbers that JSON cannot hold (NaN) become null.
Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

// Flattened "section.key" -> value of a config object.
std::map<std::string, Json> Flatten(const Json& config) {
  std::map<std::string, Json> flat;
  for (const auto& [section, entries] : config.items()) {
    if (!entries.is_object()) {
      flat[section] = entries;
      continue;
    }
    for (const auto& [key, value] : entries.items()) flat[section + "." + key] = value;
  }
  return flat;
}

std::string ValueText(const Json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

// Labels: the runs' logging.label when they have one, else the algorithm name plus the keys in
// which its groups differ (when it has several).
void LabelGroups(std::vector<Group>& groups) {
  std::map<std::string, std::vector<Group*>> by_algo;
  for (Group& g : groups) {
    if (!g.runs.front()->label.empty()) {
      g.label = g.runs.front()->label;
      continue;
    }
    by_algo[g.algo].push_back(&g);
  }
  for (auto& [algo, list] : by_algo) {
    std::set<std::string> differing;
    const auto first = Flatten(list.front()->group_config);
    for (const Group* g : list) {
      const auto flat = Flatten(g->group_config);
      for (const auto& [k, v] : flat) {
        if (k == "env.name") continue;
        const auto it = first.find(k);
        if (it == first.end() || it->second != v) differing.insert(k);
      }
    }
    for (Group* g : list) {
      std::string extra;
      const auto flat = Flatten(g->group_config);
      for (const std::string& k : differing) {
        const auto it = flat.find(k);
        extra += fmt::format("{}{}={}", extra.empty() ? "" : ", ", k,
                             it == flat.end() ? "-" : ValueText(it->second));
      }
      g->label = extra.empty() ? algo : fmt::format("{} ({})", algo, extra);
    }
  }
}

// The steps of a group's curves: those every run evaluated at, where a run that
// training.stop_when_solved ended (RunData::stopped_solved) counts as evaluated at every step
// after its last one, holding its last evaluation forward (HeldValueAt): it stopped because it
// was solved, so dropping the steps after it would cut the group's curve at its fastest seed,
// and leaving it out of them would drop exactly the seeds that did best. Without such runs these
// are the steps all runs share.
std::vector<double> CurveSteps(const Group& g) {
  std::set<double> all;
  for (const RunData* r : g.runs) all.insert(r->eval_steps.begin(), r->eval_steps.end());
  std::vector<double> steps;
  for (double step : all) {
    const bool everywhere = std::all_of(g.runs.begin(), g.runs.end(), [&](const RunData* r) {
      return std::binary_search(r->eval_steps.begin(), r->eval_steps.end(), step) ||
             (r->stopped_solved && step > r->eval_steps.back());
    });
    if (everywhere) steps.push_back(step);
  }
  return steps;
}

// A run's series value at `step` (one of CurveSteps): its evaluation there, or its last one
// after its last evaluation (a run stopped when solved, held forward).
double HeldValueAt(const RunData& r, const std::vector<double>& values, double step) {
  const auto it = std::lower_bound(r.eval_steps.begin(), r.eval_steps.end(), step);
  if (it == r.eval_steps.end()) return values.back();
  return values[static_cast<size_t>(it - r.eval_steps.begin())];
}

// The AULC of a run: its evaluation curve's normalised area (summary.json's normalized_auc),
// except that a run stopped when solved holds its last evaluation forward to max_steps, as in
// the curves (otherwise an early solve would be scored by its early, unsolved part alone).
double RunAulc(const RunData& r) {
  if (!r.stopped_solved || r.eval_steps.back() >= static_cast<double>(r.max_steps)) {
    return train::NormalizedAreaUnderCurve(r.eval_steps, r.eval_means);
  }
  std::vector<double> x = r.eval_steps, y = r.eval_means;
  x.push_back(static_cast<double>(r.max_steps));
  y.push_back(y.back());
  return train::NormalizedAreaUnderCurve(x, y);
}

// Meta-World's steps to solve: per seed the first evaluation of two in a row in which every
// episode succeeded at its last step (StepsToSolve at threshold 1 on the success rates).
constexpr double kSuccessSolved = 1.0;

class Builder {
 public:
  explicit Builder(const ReportOptions& o) : options_(o) {}

  // Each bootstrap interval gets the next stream index, in the report's fixed order.
  Interval Bootstrap(const std::vector<std::vector<double>>& per_task, const Statistic& statistic) {
    std::vector<size_t> sizes;
    for (const auto& t : per_task) sizes.push_back(t.size());
    const ResampleIndices resamples = StratifiedResamples(sizes, options_.reps, options_.seed, next_stream_++);
    return BootstrapInterval(per_task, resamples, statistic, kConfidence);
  }

  Json Summary(const std::vector<double>& x) {
    const Interval ci = Bootstrap({x}, [](const auto& s) { return Iqm(s[0]); });
    return {{"mean", Number(Mean(x))}, {"std", Number(SampleStd(x))}, {"iqm", Number(Iqm(x))},
            {"ci", {Number(ci.lo), Number(ci.hi)}}, {"values", x}};
  }

  // Probability of improvement of x over y, with an interval from resampling both.
  Json Improvement(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y) {
    std::vector<std::vector<double>> both = x;
    both.insert(both.end(), y.begin(), y.end());
    const size_t tasks = x.size();
    const Interval ci = Bootstrap(both, [tasks](const auto& s) {
      return ProbabilityOfImprovement({s.begin(), s.begin() + static_cast<long>(tasks)},
                                      {s.begin() + static_cast<long>(tasks), s.end()});
    });
    return {{"value", Number(ProbabilityOfImprovement(x, y))}, {"ci", {Number(ci.lo), Number(ci.hi)}}};
  }

  // The IQM (or, with `mean`, the mean) across seeds of a per-evaluation series (`values` of
  // each run) at every CurveSteps step, with its interval; key "iqm" or "mean".
  Json Curve(const Group& g, std::vector<double> RunData::*values, bool mean = false) {
    const std::vector<double> steps = CurveSteps(g);
    const auto statistic = [mean](std::span<const double> x) { return mean ? Mean(x) : Iqm(x); };
    Json center = Json::array(), lo = Json::array(), hi = Json::array();
    for (double step : steps) {
      std::vector<double> at;
      for (const RunData* r : g.runs) at.push_back(HeldValueAt(*r, r->*values, step));
      const Interval ci = Bootstrap({at}, [&](const auto& s) { return statistic(s[0]); });
      center.push_back(Number(statistic(at)));
      lo.push_back(Number(ci.lo));
      hi.push_back(Number(ci.hi));
    }
    return {{"steps", steps}, {mean ? "mean" : "iqm", center}, {"lo", lo}, {"hi", hi}};
  }

 private:
  const ReportOptions& options_;
  uint64_t next_stream_ = 0;
};

Json TestJson(const TTest& t) {
  return {{"t", Number(t.t)}, {"df", Number(t.df)}, {"p", Number(t.p)},
          {"significant", std::isfinite(t.p) && t.p < kSignificance}};
}

}  // namespace

std::optional<double> DefaultSolveThreshold(std::string_view task) {
  // Gymnasium's registered reward_threshold where it has one (Hopper-v5 3800, HalfCheetah-v5
  // 4800, Ant-v5 6000); for dm_control's tasks, whose returns lie in [0, 1000], 800; for
  // pendulum, -200 (an upright, nearly still pendulum from any start). The sparse and
  // position-delay variants, Walker2d and Humanoid have no common threshold: pass one with
  // --threshold TASK=VALUE.
  static const std::map<std::string, double, std::less<>> kThresholds = {
      {"hopper", 3800},          {"halfcheetah", 4800},   {"ant", 6000},
      {"cartpole-swingup", 800}, {"cartpole-swingup_sparse", 800},
      {"ball_in_cup-catch", 800}, {"reacher-easy", 800},  {"reacher-hard", 800},
      {"pendulum", -200}};
  const auto it = kThresholds.find(task);
  if (it == kThresholds.end()) return std::nullopt;
  return it->second;
}

Json BuildReport(const std::vector<RunData>& runs, const ReportOptions& options) {
  Json unfinished = Json::array();
  std::vector<Group> groups;
  for (const RunData& r : runs) {
    if (!r.finished) {
      unfinished.push_back({{"dir", r.dir.string()}, {"env", r.env}, {"algo", r.algo}, {"seed", r.seed},
                            {"last_eval_step", r.eval_steps.back()}, {"max_steps", r.max_steps}});
      continue;
    }
    auto it = std::find_if(groups.begin(), groups.end(), [&](const Group& g) {
      return g.env == r.env && g.group_config == r.group_config;
    });
    if (it == groups.end()) {
      groups.push_back({r.env, r.algo, r.algo, r.group_config, {}, {}, {}, {}});
      it = groups.end() - 1;
    }
    for (const RunData* other : it->runs) {
      if (other->seed == r.seed) {
        core::Fail(core::ErrorKind::kInputData,
                   "runs {} and {} are both seed {} of {} on {} with the same configuration: "
                   "pass only one of them", other->dir.string(), r.dir.string(), r.seed, r.algo, r.env);
      }
    }
    it->runs.push_back(&r);
  }
  if (groups.empty()) {
    core::Fail(core::ErrorKind::kInputData, "no finished run among the {} run folder(s) given ({} "
               "unfinished: they have no summary.json yet)", runs.size(), unfinished.size());
  }
  std::sort(groups.begin(), groups.end(), [](const Group& a, const Group& b) {
    return std::tie(a.env, a.algo) < std::tie(b.env, b.algo);
  });
  LabelGroups(groups);
  for (size_t i = 0; i < groups.size(); ++i) {
    for (size_t j = i + 1; j < groups.size(); ++j) {
      if (groups[i].env == groups[j].env && groups[i].label == groups[j].label) {
        core::Fail(core::ErrorKind::kInputData,
                   "two configurations on {} are both labelled \"{}\" (logging.label): e.g. {} "
                   "and {}; give them distinct labels", groups[i].env, groups[i].label,
                   groups[i].runs.front()->dir.string(), groups[j].runs.front()->dir.string());
      }
    }
  }
  std::stable_sort(groups.begin(), groups.end(), [](const Group& a, const Group& b) {
    return std::tie(a.env, a.label) < std::tie(b.env, b.label);
  });

  Builder b(options);
  Json thresholds = Json::object();
  Json group_json = Json::array();
  std::vector<std::string> tasks;
  for (Group& g : groups) {
    std::sort(g.runs.begin(), g.runs.end(), [](const RunData* x, const RunData* y) { return x->seed < y->seed; });
    if (tasks.empty() || tasks.back() != g.env) tasks.push_back(g.env);
    std::optional<double> threshold = DefaultSolveThreshold(g.env);
    if (const auto it = options.thresholds.find(g.env); it != options.thresholds.end()) threshold = it->second;
    thresholds[g.env] = threshold ? Json(*threshold) : Json(nullptr);
    Json solve_steps = Json::array();
    std::vector<double> solved_steps;
    for (const RunData* r : g.runs) {
      g.seeds.push_back(r->seed);
      g.finals.push_back(r->eval_means.back());
      g.aulcs.push_back(RunAulc(*r));
      const double s = threshold ? StepsToSolve(r->eval_steps, r->eval_means, *threshold) : -1;
      solve_steps.push_back(s >= 0 ? Json(s) : Json(nullptr));
      if (s >= 0) solved_steps.push_back(s);
    }
    Json dirs = Json::array();
    for (const RunData* r : g.runs) dirs.push_back(r->dir.string());
    group_json.push_back(
        {{"env", g.env}, {"algo", g.algo}, {"label", g.label}, {"seeds", g.seeds}, {"run_dirs", dirs},
         {"final", b.Summary(g.finals)}, {"aulc", b.Summary(g.aulcs)},
         {"curve", b.Curve(g, &RunData::eval_means)},
         {"solve", {{"threshold", threshold ? Json(*threshold) : Json(nullptr)},
                    {"solved", solved_steps.size()}, {"of", g.runs.size()}, {"steps", solve_steps},
                    {"median_steps", solved_steps.empty() ? Json(nullptr) : Json(Percentile(solved_steps, 50))}}},
         {"diagnostics", GroupDiagnostics(g.runs, options.heatmap_steps)}});
    // Success: only when every seed's eval.csv has the success column (a task with a success
    // notion), so that reports of other tasks keep their bytes.
    const bool has_success = std::all_of(g.runs.begin(), g.runs.end(),
                                         [](const RunData* r) { return !r->eval_success.empty(); });
    if (has_success) {
      Json success_steps = Json::array(), stopped = Json::array();
      std::vector<double> success_solved, final_rates;
      for (const RunData* r : g.runs) {
        const double s = StepsToSolve(r->eval_steps, r->eval_success, kSuccessSolved);
        success_steps.push_back(s >= 0 ? Json(s) : Json(nullptr));
        if (s >= 0) success_solved.push_back(s);
        final_rates.push_back(r->eval_success.back());
        stopped.push_back(r->stopped_solved ? Json(r->eval_steps.back()) : Json(nullptr));
      }
      group_json.back()["success"] = {
          {"solve", {{"threshold", kSuccessSolved}, {"solved", success_solved.size()},
                     {"of", g.runs.size()}, {"steps", success_steps},
                     {"median_steps", success_solved.empty() ? Json(nullptr)
                                                             : Json(Percentile(success_solved, 50))}}},
          {"final", {{"mean", Number(Mean(final_rates))}, {"values", final_rates}}},
          {"stopped_solved_at", stopped},
          {"curve", b.Curve(g, &RunData::eval_success, /*mean=*/true)}};
    }
  }

  // The baseline against every other group of its task.
  Json comparisons = Json::array();
  // --baseline names a group label when one has it, else every group of that algorithm.
  const bool baseline_is_label = std::any_of(groups.begin(), groups.end(), [&](const Group& g) {
    return g.label == options.baseline;
  });
  for (const Group& base : groups) {
    if (baseline_is_label ? base.label != options.baseline : base.algo != options.baseline) continue;
    for (const Group& other : groups) {
      if (&other == &base || other.env != base.env) continue;
      std::vector<double> fa, fb, aa, ab;
      for (size_t i = 0; i < base.seeds.size(); ++i) {
        const auto it = std::find(other.seeds.begin(), other.seeds.end(), base.seeds[i]);
        if (it == other.seeds.end()) continue;
        const size_t j = static_cast<size_t>(it - other.seeds.begin());
        fa.push_back(base.finals[i]);
        fb.push_back(other.finals[j]);
        aa.push_back(base.aulcs[i]);
        ab.push_back(other.aulcs[j]);
      }
      const bool paired = fa.size() >= 2;
      const TTest final_test = paired ? PairedTTestGreater(fa, fb) : WelchTTestGreater(base.finals, other.finals);
      const TTest aulc_test = paired ? PairedTTestGreater(aa, ab) : WelchTTestGreater(base.aulcs, other.aulcs);
      comparisons.push_back({{"env", base.env}, {"baseline", base.label}, {"other", other.label},
                             {"test", paired ? "paired" : "welch"},
                             {"n", paired ? static_cast<int>(fa.size()) : final_test.n},
                             {"final", TestJson(final_test)}, {"aulc", TestJson(aulc_test)},
                             {"probability_of_improvement", b.Improvement({base.finals}, {other.finals})}});
    }
  }

  // Across tasks: labels present on every task, normalised by each task's range.
  Json ranges = Json::object();
  std::map<std::string, std::pair<double, double>> range;
  for (const std::string& task : tasks) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const Group& g : groups) {
      if (g.env != task) continue;
      for (double f : g.finals) {
        lo = std::min(lo, f);
        hi = std::max(hi, f);
      }
    }
    std::string source = "min and max final return over the report's runs";
    if (const auto it = options.score_ranges.find(task); it != options.score_ranges.end()) {
      std::tie(lo, hi) = it->second;
      source = "--score-range";
    }
    range[task] = {lo, hi};
    ranges[task] = {{"lo", lo}, {"hi", hi}, {"source", source}};
  }
  std::map<std::string, std::vector<std::vector<double>>> normalised;  // label -> per task
  std::set<std::string> labels;
  for (const Group& g : groups) labels.insert(g.label);
  Json aggregate = Json::array(), excluded = Json::array();
  std::vector<double> taus;
  for (int i = 0; i <= 20; ++i) taus.push_back(i / 20.0);
  for (const std::string& label : labels) {
    std::vector<std::vector<double>> per_task;
    for (const std::string& task : tasks) {
      const auto it = std::find_if(groups.begin(), groups.end(), [&](const Group& g) {
        return g.env == task && g.label == label;
      });
      if (it == groups.end()) break;
      const auto [lo, hi] = range[task];
      std::vector<double> scores;
      for (double f : it->finals) scores.push_back(hi > lo ? (f - lo) / (hi - lo) : 0.0);
      per_task.push_back(std::move(scores));
    }
    if (per_task.size() != tasks.size()) {
      excluded.push_back(label);
      continue;
    }
    normalised[label] = per_task;
    std::vector<double> pooled;
    for (const auto& t : per_task) pooled.insert(pooled.end(), t.begin(), t.end());
    const Interval ci = b.Bootstrap(per_task, [](const auto& s) { return PooledIqm(s); });
    aggregate.push_back({{"label", label}, {"runs", pooled.size()}, {"iqm", Number(PooledIqm(per_task))},
                         {"ci", {Number(ci.lo), Number(ci.hi)}}, {"profile", PerformanceProfile(pooled, taus)}});
  }
  Json aggregate_improvement = Json::array();
  for (const auto& [label, x] : normalised) {
    if (label != options.baseline && label.rfind(options.baseline + " (", 0) != 0) continue;
    for (const auto& [other, y] : normalised) {
      if (other == label) continue;
      Json entry = b.Improvement(x, y);
      entry["baseline"] = label;
      entry["other"] = other;
      aggregate_improvement.push_back(entry);
    }
  }
  return {{"schema", "pbac-report"},
          {"version", 1},
          {"bootstrap", {{"reps", options.reps}, {"seed", options.seed}, {"confidence", kConfidence},
                         {"method", "stratified percentile bootstrap"}}},
          {"baseline", options.baseline},
          {"significance", kSignificance},
          {"tasks", tasks},
          {"thresholds", thresholds},
          {"groups", group_json},
          {"comparisons", comparisons},
          {"aggregate", {{"score_ranges", ranges}, {"taus", taus}, {"by_label", aggregate},
                         {"excluded", excluded}, {"probability_of_improvement", aggregate_improvement}}},
          {"unfinished", unfinished}};
}

namespace {

std::string Num(const Json& v, int digits = 1) {
  if (v.is_null()) return "n/a";
  return fmt::format("{:.{}f}", v.get<double>(), digits);
}

std::string MeanStd(const Json& s) { return fmt::format("{} ± {}", Num(s["mean"]), Num(s["std"])); }
std::string IqmCi(const Json& s) {
  return fmt::format("{} [{}, {}]", Num(s["iqm"]), Num(s["ci"][0]), Num(s["ci"][1]));
}
std::string PValue(const Json& test) {
  if (test["p"].is_null()) return "n/a";
  const std::string p = fmt::format("{:.3g}", test["p"].get<double>());
  return test["significant"].get<bool>() ? fmt::format("**{}**", p) : p;
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.flush();
  if (!out) core::Fail(core::ErrorKind::kIo, "cannot write {}", path.string());
}

std::string CsvField(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) {
    std::string s = v.get<std::string>();
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string quoted = "\"";
    for (char c : s) {
      quoted += c;
      if (c == '"') quoted += c;
    }
    quoted += '"';
    return quoted;
  }
  return v.dump();
}

std::string CsvLine(const std::vector<Json>& fields) {
  std::string line;
  for (size_t i = 0; i < fields.size(); ++i) {
    if (i > 0) line += ',';
    line += CsvField(fields[i]);
  }
  line += '\n';
  return line;
}

std::string FileSafe(std::string s) {
  for (char& c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  }
  return s;
}

// True when a group of `task` (every group when `task` is empty) has success records.
bool AnySuccess(const Json& r, const std::string& task = "") {
  return std::any_of(r["groups"].begin(), r["groups"].end(), [&](const Json& g) {
    return (task.empty() || g["env"] == task) && g.contains("success");
  });
}

// The success table of one task, "" when no group of it has success records.
std::string SuccessMarkdown(const Json& r, const std::string& task) {
  if (!AnySuccess(r, task)) return "";
  std::string md =
      "\nSuccess (Meta-World's protocol): an evaluation episode succeeded when the task's success "
      "held at its last step; steps to solve = the first evaluation from which two consecutive "
      "evaluations had every episode successful (success rate 1.0). Runs stopped when solved "
      "(training.stop_when_solved) hold their last evaluation forward in the curves and AULC.\n\n"
      "| algorithm | seeds | solved | median steps to solve | steps to solve per seed | final success rate (mean) | stopped when solved |\n"
      "|---|---|---|---|---|---|---|\n";
  for (const Json& g : r["groups"]) {
    if (g["env"] != task || !g.contains("success")) continue;
    const Json& s = g["success"];
    std::string per_seed, stopped;
    for (size_t i = 0; i < g["seeds"].size(); ++i) {
      const std::string seed = fmt::format("{}", g["seeds"][i].get<int64_t>());
      per_seed += fmt::format("{}{}: {}", i ? ", " : "", seed, Num(s["solve"]["steps"][i], 0));
      if (!s["stopped_solved_at"][i].is_null()) {
        stopped += fmt::format("{}{} at {}", stopped.empty() ? "" : ", ", seed,
                               Num(s["stopped_solved_at"][i], 0));
      }
    }
    md += fmt::format("| {} | {} | {}/{} | {} | {} | {} | {} |\n", g["label"].get<std::string>(),
                      g["seeds"].size(), s["solve"]["solved"].get<int>(), s["solve"]["of"].get<int>(),
                      Num(s["solve"]["median_steps"], 0), per_seed, Num(s["final"]["mean"], 2),
                      stopped.empty() ? "none" : stopped);
  }
  return md;
}

std::string Markdown(const Json& r, const std::vector<std::string>& figure_files) {
  std::string md = "# pbac report\n\n";
  size_t runs = 0;
  for (const Json& g : r["groups"]) runs += g["seeds"].size();
  md += fmt::format(
      "{} finished runs in {} groups on {} task(s); {} unfinished run(s) left out (listed at the "
      "end). Final return = the mean return of the last evaluation; AULC = the evaluation curve's "
      "area divided by its step span. Intervals: 95 % {} ({} resamples, seed {}). Comparisons: "
      "one-sided t-tests that {} is better, **bold** where p < {}.\n\n",
      runs, r["groups"].size(), r["tasks"].size(), r["unfinished"].size(),
      r["bootstrap"]["method"].get<std::string>(), r["bootstrap"]["reps"].get<int>(),
      r["bootstrap"]["seed"].get<uint64_t>(), r["baseline"].get<std::string>(),
      r["significance"].get<double>());
  for (const Json& task_json : r["tasks"]) {
    const std::string task = task_json.get<std::string>();
    const Json& threshold = r["thresholds"][task];
    md += fmt::format("## {}\n\n", task);
    // Without a return threshold the return-based solve columns would be all "n/a": they are
    // left out, and the success table (where the task has one) gives the steps to solve.
    const bool by_return = !threshold.is_null();
    md += by_return ? fmt::format("Steps to solve: first evaluation from which the mean return "
                                  "stays >= {} for two consecutive evaluations.\n\n",
                                  Num(threshold))
                    : std::string("Steps to solve by return: not computed (no --threshold for "
                                  "this task).\n\n");
    md += "| algorithm | seeds | final mean ± std | final IQM [95 % CI] | AULC mean ± std | AULC "
          "IQM [95 % CI] |";
    md += by_return ? " solved | median steps to solve |\n|---|---|---|---|---|---|---|---|\n"
                    : "\n|---|---|---|---|---|---|\n";
    for (const Json& g : r["groups"]) {
      if (g["env"] != task) continue;
      md += fmt::format("| {} | {} | {} | {} | {} | {} |", g["label"].get<std::string>(),
                        g["seeds"].size(), MeanStd(g["final"]), IqmCi(g["final"]),
                        MeanStd(g["aulc"]), IqmCi(g["aulc"]));
      const Json& s = g["solve"];
      md += by_return ? fmt::format(" {}/{} | {} |\n", s["solved"].get<int>(),
                                    s["of"].get<int>(), Num(s["median_steps"], 0))
                      : std::string("\n");
    }
    md += SuccessMarkdown(r, task);
    bool header = false;
    for (const Json& c : r["comparisons"]) {
      if (c["env"] != task) continue;
      if (!header) {
        md += "\n| comparison | test | n | final: t | final: p | AULC: t | AULC: p | P(improvement) [95 % CI] |\n";
        md += "|---|---|---|---|---|---|---|---|\n";
        header = true;
      }
      const Json& poi = c["probability_of_improvement"];
      md += fmt::format("| {} > {} | {} | {} | {} | {} | {} | {} | {} [{}, {}] |\n",
                        c["baseline"].get<std::string>(), c["other"].get<std::string>(),
                        c["test"].get<std::string>() == "paired" ? "paired t" : "Welch t", c["n"].get<int>(),
                        Num(c["final"]["t"], 2), PValue(c["final"]), Num(c["aulc"]["t"], 2),
                        PValue(c["aulc"]), Num(poi["value"], 2), Num(poi["ci"][0], 2), Num(poi["ci"][1], 2));
    }
    md += fmt::format("\n![{}](curves_{}.png)\n\n", task, FileSafe(task));
    if (const std::string d = DiagnosticsMarkdown(r, task); !d.empty()) {
      md += d;
      md += fmt::format("\n![{} diagnostics](diagnostics_{}.png)\n\n", task, FileSafe(task));
      std::set<double> map_steps;  // one figure per step, holding every group's map at it
      for (const Json& g : r["groups"]) {
        if (g["env"] != task || g["diagnostics"].is_null() || g["diagnostics"]["coverage"].is_null()) continue;
        for (const Json& map : g["diagnostics"]["coverage"]["heatmaps"]) map_steps.insert(map["step"].get<double>());
      }
      for (double step : map_steps) {
        md += fmt::format("![{} coverage at step {:.0f}](coverage_{}_{:.0f}.png)\n", task, step,
                          FileSafe(task), step);
      }
      md += "\n";
    }
  }
  const Json& agg = r["aggregate"];
  md += "## Across tasks\n\n";
  md += "Normalised final return (x - lo) / (hi - lo) per task:";
  for (const auto& [task, rg] : agg["score_ranges"].items()) {
    md += fmt::format(" {} [{}, {}] ({});", task, Num(rg["lo"]), Num(rg["hi"]), rg["source"].get<std::string>());
  }
  md += "\n\n| algorithm | runs | IQM of normalised final return [95 % CI] |\n|---|---|---|\n";
  for (const Json& a : agg["by_label"]) {
    md += fmt::format("| {} | {} | {} [{}, {}] |\n", a["label"].get<std::string>(), a["runs"].get<int>(),
                      Num(a["iqm"], 3), Num(a["ci"][0], 3), Num(a["ci"][1], 3));
  }
  if (!agg["excluded"].empty()) {
    md += "\nNot aggregated (not run on every task):";
    for (const Json& l : agg["excluded"]) md += fmt::format(" {};", l.get<std::string>());
    md += "\n";
  }
  if (!agg["probability_of_improvement"].empty()) {
    md += "\n| probability of improvement | value [95 % CI] |\n|---|---|\n";
    for (const Json& p : agg["probability_of_improvement"]) {
      md += fmt::format("| P({} > {}) | {} [{}, {}] |\n", p["baseline"].get<std::string>(),
                        p["other"].get<std::string>(), Num(p["value"], 2), Num(p["ci"][0], 2), Num(p["ci"][1], 2));
    }
  }
  md += "\n![across tasks](aggregate.png)\n";
  if (!r["unfinished"].empty()) {
    md += "\n## Unfinished runs (left out)\n\n| run folder | task | algorithm | seed | last evaluation | max steps |\n|---|---|---|---|---|---|\n";
    for (const Json& u : r["unfinished"]) {
      md += fmt::format("| {} | {} | {} | {} | {} | {} |\n", u["dir"].get<std::string>(), u["env"].get<std::string>(),
                        u["algo"].get<std::string>(), u["seed"].get<int64_t>(),
                        Num(u["last_eval_step"], 0), u["max_steps"].get<int64_t>());
    }
  }
  if (!figure_files.empty()) {
    md += "\nFigures:";
    for (const std::string& f : figure_files) md += fmt::format(" {}", f);
    md += "\n";
  }
  return md;
}

std::vector<plot::Figure> Figures(const Json& r, const fs::path& out) {
  std::vector<plot::Figure> figures;
  for (const Json& task_json : r["tasks"]) {
    const std::string task = task_json.get<std::string>();
    plot::Panel panel{.title = "", .x_label = "env steps", .y_label = "evaluation return (IQM over seeds)"};
    size_t seeds = 0;
    for (const Json& g : r["groups"]) {
      if (g["env"] != task) continue;
      const Json& c = g["curve"];
      plot::Series s{.label = fmt::format("{} ({} seeds)", g["label"].get<std::string>(), g["seeds"].size())};
      seeds = std::max(seeds, g["seeds"].size());
      for (size_t i = 0; i < c["steps"].size(); ++i) {
        s.x.push_back(c["steps"][i].get<double>());
        const auto value = [](const Json& v) { return v.is_null() ? kNaN : v.get<double>(); };
        s.y.push_back(value(c["iqm"][i]));
        s.lo.push_back(value(c["lo"][i]));
        s.hi.push_back(value(c["hi"][i]));
      }
      panel.series.push_back(std::move(s));
    }
    std::vector<plot::Panel> panels = {std::move(panel)};
    if (AnySuccess(r, task)) {  // the success rate beside the returns
      plot::Panel success{.title = "", .x_label = "env steps",
                          .y_label = "evaluation success rate (mean over seeds)"};
      for (const Json& g : r["groups"]) {
        if (g["env"] != task || !g.contains("success")) continue;
        const Json& c = g["success"]["curve"];
        plot::Series s{.label = fmt::format("{} ({} seeds)", g["label"].get<std::string>(), g["seeds"].size())};
        const auto value = [](const Json& v) { return v.is_null() ? kNaN : v.get<double>(); };
        for (size_t i = 0; i < c["steps"].size(); ++i) {
          s.x.push_back(c["steps"][i].get<double>());
          s.y.push_back(value(c["mean"][i]));
          s.lo.push_back(value(c["lo"][i]));
          s.hi.push_back(value(c["hi"][i]));
        }
        success.series.push_back(std::move(s));
      }
      panels.push_back(std::move(success));
    }
    const bool two = panels.size() == 2;
    figures.push_back({.path = (out / fmt::format("curves_{}.png", FileSafe(task))).string(),
                       .title = fmt::format("{}\n{}, shaded: 95 % bootstrap interval", task,
                                            two ? "IQM (returns) and mean (success) over seeds"
                                                : "IQM over seeds"),
                       .footer = fmt::format("{} resamples, seed {}", r["bootstrap"]["reps"].get<int>(),
                                             r["bootstrap"]["seed"].get<uint64_t>()),
                       .width_px = two ? 2000 : 1200, .height_px = 800, .panels = std::move(panels)});
  }
  const Json& agg = r["aggregate"];
  plot::Panel bars{.kind = plot::Panel::Kind::kBars, .title = "IQM of normalised final return",
                   .x_label = "", .y_label = "normalised score"};
  bars.categories = {"IQM"};
  plot::Panel profile{.title = "performance profile", .x_label = "normalised score τ",
                      .y_label = "fraction of runs with score > τ", .bounds = plot::Bounds::kNone, .step = true};
  for (const Json& a : agg["by_label"]) {
    const auto value = [](const Json& v) { return v.is_null() ? kNaN : v.get<double>(); };
    bars.series.push_back({.label = a["label"].get<std::string>(), .x = {0}, .y = {value(a["iqm"])},
                           .lo = {value(a["ci"][0])}, .hi = {value(a["ci"][1])}});
    plot::Series s{.label = a["label"].get<std::string>()};
    for (size_t i = 0; i < agg["taus"].size(); ++i) {
      s.x.push_back(agg["taus"][i].get<double>());
      s.y.push_back(value(a["profile"][i]));
    }
    profile.series.push_back(std::move(s));
  }
  figures.push_back({.path = (out / "aggregate.png").string(),
                     .title = fmt::format("across {} task(s)\nbars: 95 % stratified bootstrap interval", r["tasks"].size()),
                     .footer = "", .width_px = 1400, .height_px = 700,
                     .panels = {std::move(bars), std::move(profile)}});
  for (plot::Figure& f : DiagnosticsFigures(r, out, &FileSafe)) figures.push_back(std::move(f));
  return figures;
}

}  // namespace

void WriteRunCurves(const RunData& run, const fs::path& path) {
  plot::Series s{.label = "mean over evaluation episodes", .x = run.eval_steps, .y = run.eval_means,
                 .lo = run.eval_mins, .hi = run.eval_maxs};
  plot::Panel panel{.title = "", .x_label = "env steps", .y_label = "evaluation return",
                    .series = {std::move(s)}};
  std::vector<plot::Panel> panels = {std::move(panel)};
  if (!run.eval_success.empty()) {
    panels.push_back({.title = "", .x_label = "env steps",
                      .y_label = "evaluation success rate (at the episodes' last step)",
                      .series = {{.label = "success rate", .x = run.eval_steps, .y = run.eval_success}},
                      .bounds = plot::Bounds::kNone});
  }
  const bool two = panels.size() == 2;
  plot::WriteFigures({{.path = path.string(),
                       .title = fmt::format("{} / {} / seed {}\nshaded: lowest to highest episode return",
                                            run.env, run.algo, run.seed),
                       .footer = run.dir.filename().string(), .width_px = two ? 1800 : 1000,
                       .height_px = 650, .panels = std::move(panels)}});
}

void WriteReport(const Json& r, const fs::path& out, bool figures) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create {}: {}", out.string(), ec.message());
  std::vector<std::string> figure_files;
  if (figures) {
    const std::vector<plot::Figure> f = Figures(r, out);
    plot::WriteFigures(f);
    for (const plot::Figure& fig : f) figure_files.push_back(fs::path(fig.path).filename().string());
  }
  WriteText(out / "report.json", r.dump(2) + "\n");
  WriteText(out / "report.md", Markdown(r, figure_files));
  std::string csv = CsvLine({"env", "algo", "label", "seeds", "final_mean", "final_std", "final_iqm",
                              "final_ci_lo", "final_ci_hi", "aulc_mean", "aulc_std", "aulc_iqm",
                              "aulc_ci_lo", "aulc_ci_hi", "threshold", "solved", "median_steps_to_solve"});
  // The success columns only when a group has success records (other reports keep their bytes);
  // empty fields for the groups without.
  const bool success_columns = AnySuccess(r);
  if (success_columns) {
    csv.pop_back();
    csv += ",success_solved,success_of,success_median_steps_to_solve,final_success_rate\n";
  }
  for (const Json& g : r["groups"]) {
    std::vector<Json> fields = {g["env"], g["algo"], g["label"], g["seeds"].size(), g["final"]["mean"],
                    g["final"]["std"], g["final"]["iqm"], g["final"]["ci"][0], g["final"]["ci"][1],
                    g["aulc"]["mean"], g["aulc"]["std"], g["aulc"]["iqm"], g["aulc"]["ci"][0],
                    g["aulc"]["ci"][1], g["solve"]["threshold"], g["solve"]["solved"],
                    g["solve"]["median_steps"]};
    if (success_columns) {
      const bool has = g.contains("success");
      fields.push_back(has ? g["success"]["solve"]["solved"] : Json(nullptr));
      fields.push_back(has ? g["success"]["solve"]["of"] : Json(nullptr));
      fields.push_back(has ? g["success"]["solve"]["median_steps"] : Json(nullptr));
      fields.push_back(has ? g["success"]["final"]["mean"] : Json(nullptr));
    }
    csv += CsvLine(fields);
  }
  WriteText(out / "report.csv", csv);
  std::string comparisons = CsvLine({"env", "baseline", "other", "test", "n", "final_t", "final_p",
                                     "aulc_t", "aulc_p", "poi", "poi_ci_lo", "poi_ci_hi"});
  for (const Json& c : r["comparisons"]) {
    const Json& poi = c["probability_of_improvement"];
    comparisons += CsvLine({c["env"], c["baseline"], c["other"], c["test"], c["n"], c["final"]["t"],
                            c["final"]["p"], c["aulc"]["t"], c["aulc"]["p"], poi["value"],
                            poi["ci"][0], poi["ci"][1]});
  }
  WriteText(out / "comparisons.csv", comparisons);
}

}  // namespace pbac::report
