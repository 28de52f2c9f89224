#!/usr/bin/env bash
# training.stop_when_solved through `pbac train` and `pbac sweep` (the stop itself, its
# determinism and its checkpoints are train_test's StopWhenSolved.* on a scripted task):
#   1. bad values and a task without a success notion: exit 2, one line naming the key, no run
#      folder;
#   2. a short metaworld-reach run with the key: eval.csv's success column, eval/success_rate in
#      metrics.jsonl, final_success_rate in summary.json, no "stopped" (not solved: a random
#      policy does not reach the goal in 1000 steps);
#   3. its summary.json marked as a solved stop ("stopped": "solved", as the trainer writes it):
#      `--resume auto` with more steps does nothing (exit 0, the folder unchanged), and a sweep
#      asking for more steps counts the run done and starts nothing.
# Usage: stop_when_solved_test.sh PATH_TO_PBAC
set -u
pbac=$(readlink -f "$1")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

tiny=(--training.warmup_steps=200 --training.eval_frequency=500 --training.eval_episodes=2
      --model.actor_hidden_dim=16 --model.critic_hidden_dim=16 --training.batch_size=32
      --logging.result_path="$tmp/runs" --logging.checkpoint_every=0 --no-logging.progress)

# 1. Bad input.
expect_usage() {  # expect_usage <text> <pbac train args...>
  local want=$1; shift
  err=$("$pbac" train "${tiny[@]}" --training.max_steps=1000 "$@" 2>&1 >/dev/null); rc=$?
  [ "$rc" = 2 ] && grep -q -- "$want" <<<"$err" && [ "$(wc -l <<<"$err")" = 1 ] \
    || fail "train $*: exit $rc (want 2, one line with '$want'): $err"
}
expect_usage "training.stop_when_solved = 2: task pendulum reports no success" \
  --env.name pendulum --training.stop_when_solved 2
expect_usage "training.stop_when_solved: expected an integer >= 0" --env.name metaworld-reach \
  --training.stop_when_solved -1
expect_usage "training.stop_when_solved: expected an integer" --env.name metaworld-reach \
  --training.stop_when_solved 1.5
[ -e "$tmp/runs" ] && fail "a refused run left $(find "$tmp/runs" | head -3)"

# 2. A short run on a task with a success notion.
reach=(--env.name=metaworld-reach --training.stop_when_solved=2)
"$pbac" train "${tiny[@]}" "${reach[@]}" --training.max_steps=1000 >/dev/null 2>"$tmp/a.err" \
  || fail "metaworld-reach run: exit $? ($(tail -1 "$tmp/a.err"))"
dir=$(ls -d "$tmp"/runs/metaworld-reach/pbac/seed_001/*/ 2>/dev/null | head -1)
[ -n "$dir" ] || { echo "FAIL: no run folder"; exit 1; }
python3 - "$dir" <<'PY' || fail "the run folder's success records"
import csv, json, os, sys
d = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(d, "eval.csv"))))
assert list(rows[0]) == ["step", "episode", "return", "length", "success"], list(rows[0])
assert len(rows) == 3 * 2 and all(r["success"] in ("0", "1") for r in rows), rows
lines = [json.loads(l) for l in open(os.path.join(d, "metrics.jsonl"))]
assert "eval/success_rate" in lines[0]["schema"]["tags"]
rates = [l["eval/success_rate"] for l in lines[1:] if "eval/mean_return" in l]
by_step = {}
for r in rows:
    by_step.setdefault(int(r["step"]), []).append(int(r["success"]))
assert rates == [sum(v) / len(v) for _, v in sorted(by_step.items())], rates
# success - 1 per step: an episode's return counts its successful steps minus 500
assert all(-500 <= float(r["return"]) <= 0 and r["length"] == "500" for r in rows), rows
s = json.load(open(os.path.join(d, "summary.json")))
assert s["final_success_rate"] == rates[-1] and "stopped" not in s and s["env_steps"] == 1000, s
PY

# 3. A solved run is done for good.
python3 - "$dir/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["stopped"], s["solved_step"] = "solved", 500
json.dump(s, open(sys.argv[1], "w"), indent=2)
PY
before=$(cd "$dir" && find . -type f -exec md5sum {} + | sort)
"$pbac" train "${tiny[@]}" "${reach[@]}" --training.max_steps=2000 --resume auto >/dev/null 2>"$tmp/b.err" \
  || fail "resume auto of a solved run: exit $? ($(cat "$tmp/b.err"))"
grep -q "it was solved (training.stop_when_solved) at 1000 env steps" "$tmp/b.err" \
  || fail "resume auto of a solved run: $(cat "$tmp/b.err")"
[ "$(cd "$dir" && find . -type f -exec md5sum {} + | sort)" = "$before" ] || fail "resume auto changed the solved run"
[ "$(ls "$tmp"/runs/metaworld-reach/pbac/seed_001 | wc -l)" = 1 ] || fail "resume auto started a new run"
sets=()  # the same configuration as sweep --set flags (the sweep names the task itself)
for f in "${tiny[@]}" --training.stop_when_solved=2; do
  [ "$f" = --no-logging.progress ] || sets+=(--set "${f#--}")
done
"$pbac" sweep --algos pbac --envs metaworld-reach --seeds 1 --set training.max_steps=2000 "${sets[@]}" \
  --out "$tmp/sweep" >/dev/null 2>"$tmp/s.err" || fail "sweep over the solved run: exit $? ($(tail -2 "$tmp/s.err"))"
grep -q "pbac sweep: 1 of 1 runs done, 0 failed" "$tmp/s.err" || fail "sweep: $(cat "$tmp/s.err")"
[ "$(cd "$dir" && find . -type f -exec md5sum {} + | sort)" = "$before" ] || fail "the sweep changed the solved run"

[ "$failures" -eq 0 ] || { echo "$failures check(s) failed"; exit 1; }
echo "stop_when_solved_test: ok"
