#!/usr/bin/env bash
# `pbac sweep` end to end with real `pbac train` processes on pendulum (issue: the research loop):
#   1. a 2 algorithms x 2 seeds sweep at --jobs 2: every run done, the manifest says so, and a
#      run's metrics.jsonl / eval.csv are byte-identical to the same `pbac train` run by hand;
#      a finished run leaves curves.png (and finishes without it when matplotlib is missing);
#   2. the same sweep again starts nothing and changes no run folder;
#   3. a sweep stopped by SIGTERM leaves resumable runs (never "running"), and the same command
#      finishes them, byte-identical to uninterrupted runs;
#   4. a run killed by SIGKILL is recorded as failed (exit 137), skipped by the next sweep
#      (exit 1), run again with --retry-failed;
#   5. two writers of one run folder: a second `pbac train --resume auto` (or --resume DIR) is
#      refused with exit 2 naming the first one's pid; once the first stops, the next gets in;
#   6. bad grids stop before any run starts.
# Usage: sweep_test.sh PATH_TO_PBAC
set -u
pbac=$(readlink -f "$1")
tmp=$(mktemp -d)
trap 'pkill -P $$ 2>/dev/null; rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
state_count() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['counts'][sys.argv[2]])" "$1" "$2"; }
run_field() {  # run_field <manifest> <run id> <field>
  python3 -c "
import json, sys
m = json.load(open(sys.argv[1]))
print(next(r for r in m['runs'] if r['id'] == sys.argv[2])[sys.argv[3]])" "$@"
}
wait_for() {  # wait_for <seconds> <command...>: polls every 0.1 s
  local limit=$1; shift
  for ((i = 0; i < limit * 10; ++i)); do "$@" && return 0; sleep 0.1; done
  return 1
}

small=(--set training.warmup_steps=100 --set training.eval_frequency=300
       --set training.eval_episodes=2 --set model.actor_hidden_dim=16
       --set model.critic_hidden_dim=16 --set logging.result_path="$tmp/runs")
train_flags=(--training.warmup_steps=100 --training.eval_frequency=300 --training.eval_episodes=2
             --model.actor_hidden_dim=16 --model.critic_hidden_dim=16)

# 1. A small sweep, two at a time.
"$pbac" sweep --algos sac,td3 --envs pendulum --seeds 1-2 --set training.max_steps=900 "${small[@]}" \
  --jobs 2 --out "$tmp/s1" >"$tmp/s1.out" 2>"$tmp/s1.err" || fail "sweep 1: exit $? ($(tail -1 "$tmp/s1.err"))"
m="$tmp/s1/sweep.json"
[ "$(state_count "$m" done)" = 4 ] || fail "sweep 1: $(state_count "$m" done) of 4 runs done"
grep -q "pbac sweep: 4 of 4 runs done, 0 failed" "$tmp/s1.err" || fail "sweep 1: no closing line: $(cat "$tmp/s1.err")"
for id in pendulum/sac/seed_001 pendulum/td3/seed_002; do
  dir=$(run_field "$m" "$id" run_dir)
  [ -f "$dir/summary.json" ] || fail "sweep 1: $id has no summary.json in '$dir'"
  [ -f "$tmp/s1/logs/${id//\//__}.log" ] || fail "sweep 1: no log for $id"
done
same_as_by_hand() {  # same_as_by_hand <manifest> <seed> <steps> <what>: pendulum/sac run by hand
  local root="$tmp/by_hand_$2_$3" seed; seed=$(printf %03d "$2")
  "$pbac" train --model.name sac --env-id pendulum --seed "$2" --total-timesteps "$3" "${train_flags[@]}" \
    --logging.result_path "$root" --logging.progress=false >/dev/null 2>&1 || fail "$4: the run by hand"
  local hand swept; hand=$(ls -d "$root"/pendulum/sac/seed_$seed/*/)
  swept=$(run_field "$1" "pendulum/sac/seed_$seed" run_dir)
  for f in metrics.jsonl eval.csv; do
    cmp -s "$hand/$f" "$swept/$f" || fail "$4: $f differs from the same run by hand"
  done
}
same_as_by_hand "$m" 1 900 "sweep 1"
swept=$(run_field "$m" pendulum/sac/seed_001 run_dir)
[ "$(head -c 8 "$swept/curves.png" | od -An -tx1 | tr -d ' ')" = 89504e470d0a1a0a ] \
  || fail "sweep 1: the finished run has no curves.png"
# Without matplotlib a run still finishes (exit 0): curves.png is a convenience, not a result.
out=$(PBAC_PYTHON=/nonexistent "$pbac" train --model.name sac --env-id pendulum --total-timesteps 300 \
  "${train_flags[@]}" --logging.result_path "$tmp/nofig" --logging.progress=false 2>&1); rc=$?
[ "$rc" = 0 ] && grep -q "warning: curves.png not drawn: cannot draw figures: matplotlib" <<<"$out" \
  || fail "a run without matplotlib: exit $rc: $out"

# 2. Idempotent: nothing starts, no folder changes.
before=$(find "$tmp/runs" -type f -newer "$m" | wc -l)
stamp=$(stat -c %Y "$swept/summary.json")
sleep 1
"$pbac" sweep --algos sac,td3 --envs pendulum --seeds 1-2 --set training.max_steps=900 "${small[@]}" \
  --jobs 2 --out "$tmp/s1" >/dev/null 2>"$tmp/s1b.err" || fail "sweep 1 again: exit $?"
grep -q "4 runs, 0 to run" "$tmp/s1b.err" || fail "sweep 1 again started runs: $(head -1 "$tmp/s1b.err")"
[ "$(stat -c %Y "$swept/summary.json")" = "$stamp" ] || fail "sweep 1 again rewrote a finished run"
[ "$(run_field "$m" pendulum/sac/seed_001 attempts)" = 1 ] || fail "sweep 1 again: attempts changed"
"$pbac" sweep --status "$tmp/s1" >"$tmp/status.out" 2>&1 || fail "--status: exit $?"
[ "$(grep -c ' done ' "$tmp/status.out")" = 4 ] || fail "--status: $(cat "$tmp/status.out")"

# 3. Stopped by SIGTERM, then continued by the same command.
long=(--algos sac --envs pendulum --seeds 1-2 --set training.max_steps=6000
      --set logging.checkpoint_every=500 "${small[@]}" --jobs 2 --out "$tmp/s3")
"$pbac" sweep "${long[@]}" >/dev/null 2>"$tmp/s3.err" &
sweep_pid=$!
logs_have_steps() { grep -qs "^step [1-9]" "$tmp"/s3/logs/*.log; }
wait_for 60 logs_have_steps || fail "sweep 3: no progress in the runs' logs"
sleep 0.5
kill -TERM "$sweep_pid"; wait "$sweep_pid"; rc=$?
[ "$rc" = 143 ] || fail "sweep 3 stopped: exit $rc, want 143"
m3="$tmp/s3/sweep.json"
[ "$(state_count "$m3" running)" = 0 ] || fail "sweep 3 stopped: runs still marked running"
[ "$(state_count "$m3" failed)" = 0 ] || fail "sweep 3 stopped: runs marked failed"
grep -q "stopped: run the same command again" "$tmp/s3.err" || fail "sweep 3: no stop message"
"$pbac" sweep "${long[@]}" >/dev/null 2>"$tmp/s3b.err" || fail "sweep 3 continued: exit $? ($(tail -1 "$tmp/s3b.err"))"
[ "$(state_count "$m3" done)" = 2 ] || fail "sweep 3 continued: not every run done"
grep -q "resuming" "$tmp"/s3/logs/pendulum__sac__seed_00*.log || fail "sweep 3: no run was resumed"
same_as_by_hand "$m3" 2 6000 "sweep 3 (stopped and continued)"

# 4. A run killed by SIGKILL fails; it is retried only when asked.
kill_grid=(--algos td3 --envs pendulum --seeds 5 --set training.max_steps=20000 "${small[@]}"
           --out "$tmp/s4")
"$pbac" sweep "${kill_grid[@]}" >/dev/null 2>"$tmp/s4.err" &
sweep_pid=$!
child_pid() { pgrep -P "$sweep_pid" -f "pbac train" | head -1; }
wait_for 30 child_pid >/dev/null || fail "sweep 4: no child"
m4="$tmp/s4/sweep.json"
wait_for 30 grep -qs '"state": "running"' "$m4" || fail "sweep 4: manifest never said running"
kill -KILL "$(child_pid)"
wait "$sweep_pid"; rc=$?
[ "$rc" = 1 ] || fail "sweep 4 with a killed run: exit $rc, want 1"
[ "$(run_field "$m4" pendulum/td3/seed_005 state)" = failed ] || fail "sweep 4: killed run not failed"
[ "$(run_field "$m4" pendulum/td3/seed_005 exit_code)" = 137 ] || fail "sweep 4: exit_code not 137"
grep -q "killed by signal 9" "$m4" || fail "sweep 4: no signal in the error"
"$pbac" sweep "${kill_grid[@]}" --set training.max_steps=1000 >/dev/null 2>"$tmp/s4b.err"; rc=$?
[ "$rc" = 1 ] && grep -q "1 runs, 0 to run" "$tmp/s4b.err" || fail "sweep 4 again: exit $rc: $(cat "$tmp/s4b.err")"
[ "$(run_field "$m4" pendulum/td3/seed_005 attempts)" = 1 ] || fail "sweep 4 again started the failed run"
"$pbac" sweep "${kill_grid[@]}" --set training.max_steps=1000 --retry-failed >/dev/null 2>"$tmp/s4c.err" \
  || fail "sweep 4 --retry-failed: exit $? ($(tail -1 "$tmp/s4c.err"))"
[ "$(run_field "$m4" pendulum/td3/seed_005 state)" = done ] || fail "sweep 4 --retry-failed: not done"
[ "$(run_field "$m4" pendulum/td3/seed_005 attempts)" = 2 ] || fail "sweep 4 --retry-failed: attempts"

# 5. Two writers of one run folder.
one=(--model.name sac --env-id pendulum --seed 7 "${train_flags[@]}" --logging.result_path "$tmp/w"
     --logging.checkpoint_every 200 --logging.progress=false)
"$pbac" train "${one[@]}" --total-timesteps 400 >/dev/null 2>&1 &
first=$!
wait "$first"
dir=$(ls -d "$tmp"/w/pendulum/sac/seed_007/*/)
rm -f "$dir/summary.json"  # as if stopped after its last checkpoint
"$pbac" train "${one[@]}" --total-timesteps 200000 --resume auto >"$tmp/a.log" 2>&1 &
writer=$!
wait_for 30 grep -q "resuming" "$tmp/a.log" || fail "writer A did not resume: $(cat "$tmp/a.log")"
# (timeout: without the lock the second writer would train and tear the folder's files)
err=$(timeout 60 "$pbac" train "${one[@]}" --total-timesteps 200000 --resume auto 2>&1 >/dev/null); rc=$?
[ "$rc" = 2 ] && grep -q "is being written by process $writer" <<<"$err" \
  || fail "a second --resume auto writer: exit $rc: $err"
err=$(timeout 60 "$pbac" train "${one[@]}" --total-timesteps 200000 --resume "$dir" 2>&1 >/dev/null); rc=$?
[ "$rc" = 2 ] && grep -q "is being written by process $writer" <<<"$err" \
  || fail "a second --resume DIR writer: exit $rc: $err"
kill -TERM "$writer"; wait "$writer"; rc=$?
[ "$rc" = 143 ] || fail "writer A: exit $rc after SIGTERM, want 143"
grep -qx "$writer" "$dir/run.lock" || fail "run.lock does not hold the writer's pid"
# The lock went with its writer: the next one gets in.
"$pbac" train "${one[@]}" --total-timesteps 200000 --resume auto >"$tmp/c.log" 2>&1 &
next=$!
wait_for 30 grep -q "resuming" "$tmp/c.log" || fail "resume after the writer stopped: $(tail -1 "$tmp/c.log")"
kill -TERM "$next"; wait "$next"

# 6. Bad grids: nothing starts.
bad() {  # bad <expected text> <sweep args...>
  local want=$1; shift
  err=$("$pbac" sweep "$@" --out "$tmp/bad" 2>&1 >/dev/null); rc=$?
  [ "$rc" = 2 ] && grep -q -- "$want" <<<"$err" || fail "bad grid ($*): exit $rc: $err"
  [ ! -e "$tmp/bad" ] || fail "bad grid ($*) wrote $tmp/bad"
}
bad "names no task" --algos sac --seeds 1
bad 'an empty item' --algos sac, --envs pendulum --seeds 1
bad '"sac" is listed twice' --algos sac,sac --envs pendulum --seeds 1
bad 'unknown flag --model.kappa' --algos sac --envs pendulum --seeds 1 --set model.kappa=1
bad 'the sweep sets this key itself' --algos sac --envs pendulum --seeds 1 --set system.threads=2
bad 'sweep run pendulum/sac/seed_001' --algos sac --envs pendulum --seeds 1 --set training.max_steps=0
"$pbac" sweep --algos sac,td3 --envs pendulum --seeds 1 --set training.max_steps=900 "${small[@]}" \
  --out "$tmp/s1" >/dev/null 2>"$tmp/other.err"; rc=$?
[ "$rc" = 2 ] && grep -q "holds another sweep: its run pendulum/sac/seed_002 is not in this grid" "$tmp/other.err" \
  || fail "a smaller grid in the same folder: exit $rc: $(cat "$tmp/other.err")"

if [ "$failures" -ne 0 ]; then echo "$failures check(s) failed"; exit 1; fi
echo "sweep_test: ok"
