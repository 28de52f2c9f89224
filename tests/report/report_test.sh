#!/usr/bin/env bash
# `pbac report` over a tiny real sweep (pendulum, sac and td3 x 3 seeds): every file is written,
# each PNG is a PNG of the expected size, and the numbers in report.json are recomputed
# independently from the runs' eval.csv with numpy and scipy (final return, AULC, IQM, the
# paired one-sided t-test), and for runs with evaluation successes (refiled as metaworld-reach,
# some stopped when solved) the success steps to solve and the held-forward curves. Then bad
# inputs, each with its message and exit code.
# Usage: report_test.sh PATH_TO_PBAC PYTHON
set -u
pbac=$(readlink -f "$1")
python="$2"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

"$pbac" sweep --algos sac,td3 --envs pendulum --seeds 1-3 --set training.max_steps=800 \
  --set training.warmup_steps=100 --set training.eval_frequency=200 --set training.eval_episodes=3 \
  --set model.actor_hidden_dim=16 --set model.critic_hidden_dim=16 --set logging.result_path="$tmp/runs" \
  --jobs 2 --out "$tmp/sweep" >/dev/null 2>"$tmp/sweep.err" || { echo "sweep failed: $(tail -3 "$tmp/sweep.err")"; exit 1; }

"$pbac" report "$tmp/runs" --out "$tmp/r" --baseline sac --reps 2000 >"$tmp/r.out" 2>&1 \
  || fail "report: exit $? ($(cat "$tmp/r.out"))"
for f in report.md report.json report.csv comparisons.csv curves_pendulum.png aggregate.png; do
  [ -s "$tmp/r/$f" ] || fail "report wrote no $f"
done
"$python" - "$tmp/r" "$tmp/runs" <<'PY' || fail "report.json does not match the independent computation"
import csv, glob, json, os, struct, sys
import numpy as np
from scipy import stats

out, runs = sys.argv[1], sys.argv[2]
def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert head[12:16] == b"IHDR", f"{path} has no IHDR first"
    return struct.unpack(">II", head[16:24])
assert png_size(os.path.join(out, "curves_pendulum.png")) == (1200, 800), png_size(os.path.join(out, "curves_pendulum.png"))
assert png_size(os.path.join(out, "aggregate.png")) == (1400, 700)

def curve(run_dir):
    by_step = {}
    with open(os.path.join(run_dir, "eval.csv")) as f:
        for row in csv.DictReader(f):
            by_step.setdefault(float(row["step"]), []).append(float(row["return"]))
    steps = sorted(by_step)
    return np.array(steps), np.array([np.mean(by_step[s]) for s in steps])

report = json.load(open(os.path.join(out, "report.json")))
finals, aulcs = {}, {}
for algo in ("sac", "td3"):
    for seed in (1, 2, 3):
        (d,) = glob.glob(os.path.join(runs, "pendulum", algo, f"seed_{seed:03d}", "*"))
        x, y = curve(d)
        finals.setdefault(algo, []).append(y[-1])
        aulcs.setdefault(algo, []).append(np.trapz(y, x) / (x[-1] - x[0]))
groups = {g["label"]: g for g in report["groups"]}
assert sorted(groups) == ["sac", "td3"], sorted(groups)
for algo in ("sac", "td3"):
    g = groups[algo]
    assert g["seeds"] == [1, 2, 3], g["seeds"]
    np.testing.assert_allclose(g["final"]["values"], finals[algo], rtol=1e-12)
    np.testing.assert_allclose(g["aulc"]["values"], aulcs[algo], rtol=1e-9)
    np.testing.assert_allclose(g["final"]["iqm"], stats.trim_mean(finals[algo], 0.25), rtol=1e-12)
    np.testing.assert_allclose(g["final"]["std"], np.std(finals[algo], ddof=1), rtol=1e-9)
    lo, hi = g["final"]["ci"]
    assert min(finals[algo]) <= lo <= hi <= max(finals[algo]), (lo, hi)
    assert len(g["curve"]["steps"]) == 5, g["curve"]["steps"]
(c,) = report["comparisons"]
assert (c["baseline"], c["other"], c["test"], c["n"]) == ("sac", "td3", "paired", 3), c
want = stats.ttest_rel(finals["sac"], finals["td3"], alternative="greater")
np.testing.assert_allclose([c["final"]["t"], c["final"]["p"]], [want.statistic, want.pvalue], rtol=1e-9)
want = stats.ttest_rel(aulcs["sac"], aulcs["td3"], alternative="greater")
np.testing.assert_allclose([c["aulc"]["t"], c["aulc"]["p"]], [want.statistic, want.pvalue], rtol=1e-9)
u = stats.mannwhitneyu(finals["sac"], finals["td3"]).statistic / 9
np.testing.assert_allclose(c["probability_of_improvement"]["value"], u, rtol=1e-12)
assert report["bootstrap"]["reps"] == 2000
rows = list(csv.DictReader(open(os.path.join(out, "report.csv"))))
assert [r["label"] for r in rows] == ["sac", "td3"], rows

# The exploration diagnostics, recomputed from every run's diagnostics.jsonl.
for algo in ("sac", "td3"):
    lines = []
    for seed in (1, 2, 3):
        (d,) = glob.glob(os.path.join(runs, "pendulum", algo, f"seed_{seed:03d}", "*"))
        with open(os.path.join(d, "diagnostics.jsonl")) as f:
            lines.append([json.loads(l) for l in f])
    schema = lines[0][0]["schema"]["coverage"]
    g = groups[algo]["diagnostics"]
    assert g["steps"] == [e["step"] for e in lines[0][1:]], g["steps"]
    num = lambda v: float("nan") if isinstance(v, str) else float(v)
    for name in ("coverage_cells", "critic_std_probe", "rewarded_episode_share"):
        per_step = np.array([[num(e[name]) for e in run[1:]] for run in lines])
        want = [np.nanmean(c) if np.isfinite(c).any() else None for c in per_step.T]
        got = g["series"][name]["mean"]
        for w, v in zip(want, got):
            assert (w is None and v is None) or abs(w - v) <= 1e-9 * (1 + abs(w)), (name, want, got)
    firsts = [next((e["step"] for e in run[1:] if e["rewarded_episodes"] > 0), None) for run in lines]
    assert g["first_rewarded_step"] == firsts, (g["first_rewarded_step"], firsts)
    n = schema["cells_per_axis"]
    grid = np.zeros(n * n, dtype=np.int64)
    for run in lines:
        for x, y, visits in run[-1]["cells"]:
            grid[y * n + x] += visits
    (hm,) = g["coverage"]["heatmaps"]
    assert hm["step"] == lines[0][-1]["step"] and hm["grid"] == grid.tolist(), hm["step"]
    # every training step of every seed is in a cell: 800 steps x 3 seeds
    assert grid.sum() == 3 * 800, grid.sum()
assert png_size(os.path.join(out, "diagnostics_pendulum.png")) == (2200, 650)
assert png_size(os.path.join(out, "coverage_pendulum_800.png")) == (2 * 520 + 80, 560)
PY
grep -q "### Exploration diagnostics" "$tmp/r/report.md" || fail "report.md has no diagnostics section"
# --copy-runs: the output folder alone regenerates the same tables.
"$pbac" report "$tmp/runs" --out "$tmp/c" --baseline sac --reps 2000 --copy-runs --no-figures >/dev/null 2>&1 || fail "report --copy-runs"
[ "$(find "$tmp/c/runs" -type f | wc -l)" = 24 ] || fail "--copy-runs: expected 4 files x 6 runs: $(find "$tmp/c/runs" -type f)"
find "$tmp/c/runs" -name '*.pbac' -o -name metrics.jsonl | grep -q . && fail "--copy-runs copied more than the small files"
"$pbac" report "$tmp/c/runs" --out "$tmp/c2" --baseline sac --reps 2000 --no-figures >/dev/null 2>&1 || fail "report of the copies"
"$python" -c "
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for g in a['groups'] + b['groups']: g.pop('run_dirs')
assert a['groups'] == b['groups'] and a['comparisons'] == b['comparisons']
" "$tmp/c/report.json" "$tmp/c2/report.json" || fail "the copied runs give another report"
grep -q "| sac > td3 | paired t | 3 |" "$tmp/r/report.md" || fail "report.md has no comparison row: $(cat "$tmp/r/report.md")"
grep -q "2000 resamples" "$tmp/r/report.md" || fail "report.md does not print the resample count"
# The same seed gives the same report.
"$pbac" report "$tmp/runs" --out "$tmp/r2" --baseline sac --reps 2000 >/dev/null 2>&1 || fail "second report"
cmp -s "$tmp/r/report.json" "$tmp/r2/report.json" || fail "two reports of the same runs differ"

# Success (tasks with a success notion): the sweep's runs refiled as metaworld-reach runs whose
# eval.csv has a success column with scripted per-evaluation success counts, some of them cut
# short as training.stop_when_solved leaves them ("stopped": "solved" in summary.json). The
# success steps to solve, solved/of, median, final success rate, the held-forward curves and
# AULC are recomputed here from the files alone.
"$python" - "$tmp/runs" "$tmp/succ" <<'PY' || fail "cannot build the success runs"
import glob, json, os, shutil, sys
runs, out = sys.argv[1:]
# Successful episodes (of 3) per evaluation (steps 0, 200, ..., 800); None: the run stopped there.
plans = {("sac", 1): [0, 1, 3, 3, None], ("sac", 2): [0, 3, 2, 3, 3], ("sac", 3): [0, 0, 3, 0, 1],
         ("td3", 1): [3, 3, None, None, None], ("td3", 2): [0, 0, 0, 0, 0], ("td3", 3): [0, 0, 0, 3, 3]}
for (algo, seed), plan in plans.items():
    (src,) = glob.glob(os.path.join(runs, "pendulum", algo, f"seed_{seed:03d}", "*"))
    dst = os.path.join(out, "metaworld-reach", algo, f"seed_{seed:03d}", os.path.basename(src))
    os.makedirs(dst)
    for f in ("config.json", "summary.json"):
        shutil.copy(os.path.join(src, f), dst)
    j = json.load(open(os.path.join(dst, "config.json")))
    j["config"]["env"]["name"] = "metaworld-reach"
    json.dump(j, open(os.path.join(dst, "config.json"), "w"))
    lines = open(os.path.join(src, "eval.csv")).read().splitlines()
    assert lines[0] == "step,episode,return,length" and len(lines) == 16, lines
    rows = ["step,episode,return,length,success"]
    for k, line in enumerate(lines[1:]):
        count = plan[k // 3]
        if count is None:
            break
        rows.append(f"{line},{1 if k % 3 < count else 0}")
    open(os.path.join(dst, "eval.csv"), "w").write("\n".join(rows) + "\n")
    if None in plan:
        s = json.load(open(os.path.join(dst, "summary.json")))
        s["stopped"], s["solved_step"] = "solved", 200 * (plan.index(None) - 2)
        s["env_steps"] = 200 * (plan.index(None) - 1)
        json.dump(s, open(os.path.join(dst, "summary.json"), "w"))
PY
"$pbac" report "$tmp/succ" --out "$tmp/s" --baseline sac --reps 500 >"$tmp/s.out" 2>&1 || fail "success report: exit $? ($(cat "$tmp/s.out"))"
"$python" - "$tmp/s" "$tmp/succ" <<'PY' || fail "the success statistics do not match the independent computation"
import csv, glob, json, os, struct, sys
import numpy as np
out, runs = sys.argv[1:]
report = json.load(open(os.path.join(out, "report.json")))
assert report["unfinished"] == [], report["unfinished"]  # stopped when solved = finished
groups = {g["label"]: g for g in report["groups"]}
for algo in ("sac", "td3"):
    g, data = groups[algo], []
    for seed in (1, 2, 3):
        (d,) = glob.glob(os.path.join(runs, "metaworld-reach", algo, f"seed_{seed:03d}", "*"))
        by_step = {}
        for row in csv.DictReader(open(os.path.join(d, "eval.csv"))):
            by_step.setdefault(float(row["step"]), []).append((float(row["return"]), int(row["success"])))
        steps = sorted(by_step)
        means = [np.mean([r for r, _ in by_step[s]]) for s in steps]
        rates = [np.mean([x for _, x in by_step[s]]) for s in steps]
        stopped = json.load(open(os.path.join(d, "summary.json"))).get("stopped") == "solved"
        data.append((steps, means, rates, stopped))
    solve = [next((s[i] for i in range(len(s) - 1) if r[i] == 1 and r[i + 1] == 1), None)
             for s, _, r, _ in data]
    got = g["success"]["solve"]
    assert got["steps"] == solve, (algo, got["steps"], solve)
    solved = [x for x in solve if x is not None]
    assert (got["solved"], got["of"], got["threshold"]) == (len(solved), 3, 1.0), got
    assert got["median_steps"] == (float(np.median(solved)) if solved else None), got
    np.testing.assert_allclose(g["success"]["final"]["values"], [r[-1] for _, _, r, _ in data])
    np.testing.assert_allclose(g["success"]["final"]["mean"], np.mean([r[-1] for _, _, r, _ in data]))
    assert g["success"]["stopped_solved_at"] == [s[-1] if st else None for s, _, _, st in data]
    # Curves: every step some run has, where each run has it or stopped when solved before it,
    # a stopped run holding its last evaluation forward.
    every = sorted(set().union(*[s for s, _, _, _ in data]))
    keep = [x for x in every if all(x in s or (st and x > s[-1]) for s, _, _, st in data)]
    held = lambda s, v, x: v[s.index(x)] if x in s else v[-1]
    assert g["curve"]["steps"] == keep and g["success"]["curve"]["steps"] == keep, (g["curve"]["steps"], keep)
    want = [np.mean([held(s, r, x) for s, _, r, _ in data]) for x in keep]
    np.testing.assert_allclose(g["success"]["curve"]["mean"], want, rtol=1e-12)
    from scipy import stats
    want = [stats.trim_mean([held(s, m, x) for s, m, _, _ in data], 0.25) for x in keep]
    np.testing.assert_allclose(g["curve"]["iqm"], want, rtol=1e-12)
    # AULC: a stopped run's curve held forward to max_steps (800).
    aulc = []
    for s, m, _, st in data:
        x, y = list(s), list(m)
        if st and x[-1] < 800:
            x.append(800.0)
            y.append(y[-1])
        aulc.append(np.trapz(y, x) / (x[-1] - x[0]))
    np.testing.assert_allclose(g["aulc"]["values"], aulc, rtol=1e-9)
    np.testing.assert_allclose(g["final"]["values"], [m[-1] for _, m, _, _ in data], rtol=1e-12)
assert groups["sac"]["success"]["solve"]["steps"] == [400.0, 600.0, None]  # the plans, by hand
assert groups["td3"]["success"]["solve"]["steps"] == [0.0, None, 600.0]
assert groups["td3"]["curve"]["steps"] == [0.0, 200.0, 400.0, 600.0, 800.0]
rows = {r["label"]: r for r in csv.DictReader(open(os.path.join(out, "report.csv")))}
assert (rows["sac"]["success_solved"], rows["sac"]["success_of"], rows["sac"]["success_median_steps_to_solve"]) == ("2", "3", "500.0"), rows["sac"]
with open(os.path.join(out, "curves_metaworld-reach.png"), "rb") as f:
    head = f.read(24)
assert struct.unpack(">II", head[16:24]) == (2000, 800)  # returns and success side by side
PY
grep -q "| sac | 3 | 2/3 | 500 | 1: 400, 2: 600, 3: n/a | 0.78 | 1 at 600 |" "$tmp/s/report.md" \
  || fail "report.md has no success row for sac: $(grep -A4 '^Success' "$tmp/s/report.md")"
# Without a return threshold (metaworld-reach has none) the return table has no solve columns.
grep -q "^Steps to solve by return: not computed" "$tmp/s/report.md" \
  && ! grep -q "AULC IQM \[95 % CI\] | solved |" "$tmp/s/report.md" \
  || fail "report.md without a return threshold: $(grep -A3 '^Steps to solve' "$tmp/s/report.md")"
grep -q "AULC IQM \[95 % CI\] | solved | median steps to solve |" "$tmp/r/report.md" \
  || fail "report.md with a return threshold has no solve columns"
grep -q "success_solved" "$tmp/r/report.csv" && fail "report.csv of runs without success has success columns"
grep -q "^Success" "$tmp/r/report.md" && fail "report.md of runs without success has a success table"
f=$(ls "$tmp"/succ/metaworld-reach/sac/seed_002/*/eval.csv)
cp "$f" "$tmp/eval.bak"
sed -i '3s/,[01]$/,2/' "$f"

expect() {  # expect <exit code> <text> <pbac report args...>
  local code=$1 want=$2; shift 2
  err=$("$pbac" report "$@" 2>&1 >/dev/null); rc=$?
  [ "$rc" = "$code" ] && grep -q -- "$want" <<<"$err" || fail "report $*: exit $rc (want $code, '$want'): $err"
}
mkdir -p "$tmp/empty"
expect 3 "no run folders in" "$tmp/empty" --out "$tmp/x"
expect 2 "is not a folder" "$tmp/nowhere" --out "$tmp/x"
expect 2 "expected TASK=VALUE" "$tmp/runs" --threshold pendulum --out "$tmp/x"
expect 2 "is not a finite number" "$tmp/runs" --threshold pendulum=abc --out "$tmp/x"
expect 2 "expected LO < HI" "$tmp/runs" --score-range pendulum=1:0 --out "$tmp/x"

# --groups keeps the named groups' runs only, and refuses a name no run has.
"$pbac" report "$tmp/runs" --out "$tmp/g" --groups td3 --baseline td3 --reps 2000 --no-figures >/dev/null 2>&1 \
  || fail "report --groups td3: exit $?"
"$python" - "$tmp/g/report.json" <<'PY' || fail "report --groups td3 kept other groups"
import json, sys
r = json.load(open(sys.argv[1]))
assert [g["label"] for g in r["groups"]] == ["td3"], [g["label"] for g in r["groups"]]
assert len(r["groups"][0]["seeds"]) == 3, r["groups"][0]["seeds"]
PY
expect 2 "--groups redq: no run of that group (the runs' groups: sac, td3)" "$tmp/runs" --groups sac,redq --out "$tmp/x"

# A run written before pbac had a key (its config.json lacks it) groups with the runs that record
# the key's default, and apart from one that sets another value.
cp -r "$tmp/runs" "$tmp/old_runs"
"$python" - "$tmp/old_runs" <<'PY' || fail "could not edit the copied runs' config.json"
import glob, json, os, sys
root = sys.argv[1]
def edit(seed, change):
    (path,) = glob.glob(os.path.join(root, "pendulum", "td3", f"seed_{seed:03d}", "*", "config.json"))
    j = json.load(open(path))
    change(j["config"])
    json.dump(j, open(path, "w"), indent=2)
edit(1, lambda c: c["training"].pop("stop_when_solved"))  # an older build: the key at its default
edit(2, lambda c: c["env"].pop("dense_reward"))
PY
"$pbac" report "$tmp/old_runs" --out "$tmp/old" --baseline sac --reps 2000 --no-figures >/dev/null 2>&1 \
  || fail "report over runs with keys missing: exit $?"
"$python" - "$tmp/old/report.json" <<'PY' || fail "runs without a key did not group with those at its default"
import json, sys
r = json.load(open(sys.argv[1]))
groups = {g["label"]: len(g["seeds"]) for g in r["groups"]}
assert groups == {"sac": 3, "td3": 3}, groups
PY
"$python" - "$tmp/old_runs" <<'PY' || fail "could not edit the copied runs' config.json"
import glob, json, os, sys
(path,) = glob.glob(os.path.join(sys.argv[1], "pendulum", "td3", "seed_003", "*", "config.json"))
j = json.load(open(path))
j["config"]["training"]["stop_when_solved"] = 2
json.dump(j, open(path, "w"), indent=2)
PY
"$pbac" report "$tmp/old_runs" --out "$tmp/old2" --baseline sac --reps 2000 --no-figures >/dev/null 2>&1 \
  || fail "report over runs with another value: exit $?"
"$python" - "$tmp/old2/report.json" <<'PY' || fail "a run with another value grouped with those at the default"
import json, sys
r = json.load(open(sys.argv[1]))
groups = sorted((g["label"], len(g["seeds"])) for g in r["groups"])
assert groups == [("sac", 3), ("td3 (training.stop_when_solved=0)", 2),
                  ("td3 (training.stop_when_solved=2)", 1)], groups
PY
expect 3 'eval.csv:3: the success "2" is not 0 or 1' "$tmp/succ" --out "$tmp/x"
cp "$tmp/eval.bak" "$f"

# A run filed under another task's name.
mkdir -p "$tmp/moved/cartpole-swingup/sac/seed_001"
cp -r "$(ls -d "$tmp"/runs/pendulum/sac/seed_001/*)" "$tmp/moved/cartpole-swingup/sac/seed_001/"
expect 3 "is filed under cartpole-swingup/sac/seed_001 but its config.json is task pendulum" "$tmp/moved" --out "$tmp/x"

# The same seed twice in one group.
cp -r "$tmp/runs" "$tmp/dup"
cp -r "$(ls -d "$tmp"/dup/pendulum/td3/seed_002/*)" "$tmp/dup/pendulum/td3/seed_002/20990101-000000-copy"
expect 3 "are both seed 2 of td3 on pendulum" "$tmp/dup" --out "$tmp/x"

# A run without evaluations, and one whose return is not finite.
cp -r "$tmp/runs" "$tmp/noeval"
head -1 "$(ls "$tmp"/noeval/pendulum/sac/seed_003/*/eval.csv)" >"$tmp/h" && mv "$tmp/h" "$(ls "$tmp"/noeval/pendulum/sac/seed_003/*/eval.csv)"
expect 3 "has no evaluations" "$tmp/noeval" --out "$tmp/x"
cp -r "$tmp/runs" "$tmp/nan"
f=$(ls "$tmp"/nan/pendulum/td3/seed_001/*/eval.csv)
sed -i '3s/,[^,]*,\([^,]*\)$/,nan,\1/' "$f"
expect 5 "the return is nan: the run diverged" "$tmp/nan" --out "$tmp/x"

# logging.label names a group; two configurations with one label on a task are refused.
cp -r "$tmp/runs" "$tmp/labelled"
for f in "$tmp"/labelled/pendulum/td3/seed_*/*/config.json; do
  "$python" -c "
import json, sys
j = json.load(open(sys.argv[1])); j['config']['logging']['label'] = sys.argv[2]
json.dump(j, open(sys.argv[1], 'w'))" "$f" "td3:tuned"
done
"$pbac" report "$tmp/labelled" --out "$tmp/l" --baseline td3:tuned --reps 500 --no-figures >/dev/null 2>&1 || fail "labelled report"
"$python" -c "
import json, sys
r = json.load(open(sys.argv[1]))
assert sorted(g['label'] for g in r['groups']) == ['sac', 'td3:tuned'], [g['label'] for g in r['groups']]
(c,) = r['comparisons']; assert (c['baseline'], c['other']) == ('td3:tuned', 'sac'), c
" "$tmp/l/report.json" || fail "logging.label does not name the group"
for f in "$tmp"/labelled/pendulum/sac/seed_*/*/config.json; do
  "$python" -c "
import json, sys
j = json.load(open(sys.argv[1])); j['config']['logging']['label'] = 'td3:tuned'
json.dump(j, open(sys.argv[1], 'w'))" "$f"
done
expect 3 'two configurations on pendulum are both labelled "td3:tuned"' "$tmp/labelled" --out "$tmp/x"

# A damaged diagnostics.jsonl is refused naming its line.
cp -r "$tmp/runs" "$tmp/baddiag"
f=$(ls "$tmp"/baddiag/pendulum/sac/seed_001/*/diagnostics.jsonl)
sed -i '3s/"cells":\[\[[0-9]*,/"cells":[[99,/' "$f"
expect 3 "diagnostics.jsonl:3: cell \[99," "$tmp/baddiag" --out "$tmp/x"
f=$(ls "$tmp"/baddiag/pendulum/sac/seed_001/*/diagnostics.jsonl)
sed -i '3s/.*/{"step": 1}/' "$f"
expect 3 "diagnostics.jsonl:3: no \"critic_std_probe\"" "$tmp/baddiag" --out "$tmp/x"

# Finished and unfinished runs: the unfinished one is listed, never silently dropped.
cp -r "$tmp/runs" "$tmp/mixed"
rm "$(ls "$tmp"/mixed/pendulum/td3/seed_003/*/summary.json)"
"$pbac" report "$tmp/mixed" --out "$tmp/m" --baseline sac --reps 500 >/dev/null 2>"$tmp/m.err" || fail "mixed report: exit $?"
grep -q "1 unfinished run(s) left out" "$tmp/m.err" || fail "mixed report: no unfinished note: $(cat "$tmp/m.err")"
grep -q "## Unfinished runs" "$tmp/m/report.md" && grep -q "seed_003" "$tmp/m/report.md" \
  || fail "mixed report: report.md does not list the unfinished run"
"$python" -c "
import json, sys
r = json.load(open(sys.argv[1]))
g = {x['label']: x for x in r['groups']}
assert g['td3']['seeds'] == [1, 2] and len(r['unfinished']) == 1, (g['td3']['seeds'], r['unfinished'])
" "$tmp/m/report.json" || fail "mixed report: the unfinished run is not kept apart"
rm "$tmp"/mixed/pendulum/*/seed_*/*/summary.json
expect 3 "no finished run among the 6 run folder(s) given (6 unfinished" "$tmp/mixed" --out "$tmp/x"

if [ "$failures" -ne 0 ]; then echo "$failures check(s) failed"; exit 1; fi
echo "report_test: ok"
