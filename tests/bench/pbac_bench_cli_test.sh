#!/usr/bin/env bash
# pbac-bench's argument errors as a user meets them: exit code 2 and one clear line, suggest
# refusing impossible budgets (tests/bench/pbac_bench_test.cc checks the outputs themselves).
# Usage: pbac_bench_cli_test.sh PATH_TO_PBAC_BENCH
set -u
bench="$1"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

expect() {  # expect <exit code> <text in stderr> <args...>
  local want_rc=$1 want_text=$2; shift 2
  local err rc
  err=$("$bench" "$@" 2>&1 >/dev/null); rc=$?
  if [ "$rc" -ne "$want_rc" ] || ! grep -qF -- "$want_text" <<<"$err"; then
    fail "pbac-bench $*: exit $rc (want $want_rc), stderr: $err"
  elif [ "$(wc -l <<<"$err")" -ne 1 ]; then
    fail "pbac-bench $*: message is not one line: $err"
  fi
}

# Argument errors: exit 2, one line.
expect 2 "" no-such-subcommand
expect 2 "--no-such-flag" update --no-such-flag 3
expect 2 "--num-critics" update --num-critics abc
expect 2 "--num-critics 1: model.num_critics: expected an integer in [2, 1024], got 1" update --num-critics 1
expect 2 "--num-critics 1: model.num_critics: expected an integer in [2" sweep --bench update --num-critics 2,1
expect 2 "--threads = 0: expected an integer in [1," update --threads 0
expect 2 "--threads = 100000: expected an integer in [1," env --threads 100000
expect 2 "did you mean 'hopper'?" update --env hoper
expect 2 "did you mean 'hopper'?" env --env hoper
expect 2 "--agent: model.name = pbca: unknown algorithm; known: pbac, sac, redq, td3, drnd, bootdqnp, ben, sunrise; did you mean pbac?" update --agent pbca
expect 2 "--num-critics: agent sunrise has a fixed critic count (no model.num_critics)" update --agent sunrise --num-critics 4
expect 2 "--batch-size 0: training.batch_size = 0: expected an integer >= 1" update --batch-size 0
expect 2 "--repetitions = 0: expected an integer >= 1" env --repetitions 0
expect 2 "--min-time = -1: expected a finite number of seconds >= 0" update --min-time -1
expect 2 "--num-critics takes one value here" update --num-critics 2,5
expect 2 "--bench" sweep --bench nope
expect 2 "--num-critics does not apply to --bench env" sweep --bench env --num-critics 2,5
expect 2 "--steps = 0: expected an integer >= 1" train --steps 0
expect 2 "--budget-hours = 0: expected a finite number of hours > 0" suggest --env pendulum --budget-hours 0 --steps 1000
expect 2 "--budget-hours = -1: expected a finite number of hours > 0" suggest --env pendulum --budget-hours -1 --steps 1000
expect 2 "--budget-hours = nan: expected a finite number of hours > 0" suggest --env pendulum --budget-hours nan --steps 1000
expect 2 "did you mean 'pendulum'?" suggest --env pendulm --budget-hours 1 --steps 1000
# Even the fastest measured setting is over budget: refused, with the fastest prediction.
expect 2 "the fastest measured setting" suggest --env pendulum --budget-hours 1e-9 --steps 1000000 \
  --threads 1 --width 8 --batch-size 8 --repetitions 1 --min-time 0.005 --warmup 0 --json

[ "$failures" -eq 0 ] && echo "pbac_bench_cli_test: ok"
exit $((failures > 0))
