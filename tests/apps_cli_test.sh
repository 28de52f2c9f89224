#!/usr/bin/env bash
# The pbac command line as a user runs it: exit codes and one-line messages for bad input, and
# `pbac envs --json`. Usage: apps_cli_test.sh PATH_TO_PBAC
set -u
pbac="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0

expect() {  # expect <exit code> <text in stderr> <args...>
  local want_rc=$1 want_text=$2; shift 2
  local err rc
  err=$("$pbac" "$@" 2>&1 >/dev/null); rc=$?
  if [ "$rc" -ne "$want_rc" ] || ! grep -qF -- "$want_text" <<<"$err"; then
    echo "FAIL: pbac $*: exit $rc (want $want_rc), stderr: $err"; failures=$((failures + 1))
  elif [ "$(wc -l <<<"$err")" -ne 1 ]; then
    echo "FAIL: pbac $*: message is not one line: $err"; failures=$((failures + 1))
  fi
}

expect 2 "did you mean --training.gamma?" train --training.gama 0.99
expect 2 "did you mean hopper?" train --env-id hoper
expect 2 "expected an integer" train --seed abc
expect 2 "expected an integer >= 0" train --seed -1
expect 2 "expected an integer in [0, 9223372036854775807]" train --seed 1180591620717411303424
printf '[training]\ngama = 0.99\n' > "$tmp/run.toml"
expect 2 "unknown key training.gama in $tmp/run.toml:2:1" train --config "$tmp/run.toml"
expect 2 "cannot read config file" train --config "$tmp/missing.toml"
expect 2 "unknown env 'hoper'" rollout --env hoper
expect 2 "--steps = 0" rollout --steps 0
expect 2 "" no-such-command

json=$("$pbac" envs --json) || { echo "FAIL: pbac envs --json"; failures=$((failures + 1)); }
for key in '"id": "hopper"' '"obs_dim": 11' '"act_dim": 3' '"max_episode_steps": 1000' '"dt": 0.008'; do
  grep -qF "$key" <<<"$json" || { echo "FAIL: envs --json lacks $key"; failures=$((failures + 1)); }
done

if [ $failures -eq 0 ]; then echo "apps_cli_test: all passed"; else echo "apps_cli_test: $failures failed"; fi
exit $((failures > 0))
