#!/usr/bin/env bash
# No user input ends in an internal error (exit 70) or a signal: a table of bad inputs for every
# subcommand of pbac and pbac-bench, plus every `pbac train` key of every algorithm given each of
# a set of bad values. Each must exit with one of the documented codes (0 where the value turns
# out to be valid, 2 usage, 3 input data, 4 I/O, 5 numerical) and print at most one line.
# Usage: bad_input_table_test.sh PATH_TO_PBAC PATH_TO_PBAC_BENCH
set -u
pbac="$1"
bench="$2"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
checked=0

# check <program> <args...>: exit code in {0, 2, 3, 4, 5} and at most one error line (a line
# starting with "<program name>: ").
check() {
  local err rc prefix
  err=$(timeout 120 "$@" 2>&1 >/dev/null); rc=$?
  prefix="$(basename "$1"): "
  checked=$((checked + 1))
  case "$rc" in
    0|2|3|4|5) ;;
    *) echo "FAIL: exit $rc: $*: $err"; failures=$((failures + 1)); return ;;
  esac
  if [ "$(grep -c "^$prefix" <<<"$err")" -gt 1 ]; then
    echo "FAIL: more than one error line: $*: $err"; failures=$((failures + 1))
  fi
}

# A value that turns out to be valid starts a real run, so every train invocation carries tiny
# settings. A flag may be given once: check_train ARGS... leaves out the tiny settings ARGS set.
declare -A tiny_settings=(
  [--env.name]=pendulum [--training.max_steps]=8 [--training.warmup_steps]=4
  [--training.eval_frequency]=8 [--training.eval_episodes]=1 [--training.batch_size]=4
  [--training.buffer_size]=64 [--model.actor_hidden_dim]=4 [--model.critic_hidden_dim]=4
  [--logging.result_path]="$tmp/runs" [--logging.checkpoint_every]=0)
check_train() {
  local tiny=(--no-logging.progress) key arg given
  for key in "${!tiny_settings[@]}"; do
    given=0
    for arg in "$@"; do [ "$arg" != "$key" ] || given=1; done
    [ "$given" -eq 1 ] || tiny+=("$key" "${tiny_settings[$key]}")
  done
  check "$pbac" train "${tiny[@]}" "$@"
}

# Every key, with the first algorithm that has it, given each bad value. Keys are read from
# --help-keys so that a new key is covered without editing this table.
bad_values=(abc "" 1e999 -1e999 nan -1 0 99999999999999999999999 "1,2")
declare -A seen=()
for algo in pbac sac redq td3 drnd bootdqnp ben sunrise; do
  keys=$("$pbac" train --model.name "$algo" --help-keys | grep -oE '^  --(\[no-\])?[a-z_]+\.[a-z_]+' \
         | sed 's/\[no-\]//' | sort -u)
  [ -n "$keys" ] || { echo "FAIL: no keys for $algo"; failures=$((failures + 1)); }
  for key in $keys; do
    [ -z "${seen[$key]:-}" ] || continue
    seen[$key]=1
    # logging.result_path has its own rows below: a valid value would write outside $tmp.
    [ "$key" != --logging.result_path ] || continue
    for value in "${bad_values[@]}"; do
      check_train --model.name "$algo" "$key" "$value"
    done
  done
done
[ "${#seen[@]}" -ge 50 ] || { echo "FAIL: only ${#seen[@]} keys found"; failures=$((failures + 1)); }

# Paths: empty, a file where a folder is expected, pseudo file systems, unwritable, missing.
: > "$tmp/a-file"
mkdir -p "$tmp/ro" && chmod 555 "$tmp/ro"
for path in "" "$tmp/a-file" "$tmp/a-file/sub" /proc/pbac /sys/pbac "$tmp/ro/sub" /dev/null; do
  check_train --logging.result_path "$path"
  check "$pbac" sweep --algos sac --envs pendulum --seeds 1 --dry-run --out "$path"
  check "$pbac" report "$tmp/runs" --out "$path"
  check "$pbac" export --run "$tmp/none" --out "$path"
  check "$pbac" eval --run "$path"
  check "$bench" sweep --bench update --num-critics 2,4 --out "$path"
done

# Whole configurations too big for the machine (memory estimated before anything is allocated).
check_train --model.critic_hidden_dim 1000000
check_train --model.num_critics 100000 --model.critic_hidden_dim 4096
check_train --model.actor_hidden_dim 2000000
check_train --training.batch_size 65536 --model.critic_hidden_dim 65536
check_train --training.buffer_size 999999999999 --env.name humanoid

# Config files: missing, a folder, not TOML, wrong types, binary junk.
printf 'training = [1,\n' > "$tmp/broken.toml"
printf '[training]\nbatch_size = "big"\n' > "$tmp/types.toml"
head -c 4096 /dev/urandom > "$tmp/junk.toml"
for cfg in "$tmp/missing.toml" "$tmp" "$tmp/broken.toml" "$tmp/types.toml" "$tmp/junk.toml" ""; do
  check_train --config "$cfg"
  check "$pbac" sweep "$cfg" --dry-run --out "$tmp/sweeps/x"
done
check_train --env.model_file "$tmp/junk.toml"
check_train --env.model_file "$tmp"
check_train --resume "$tmp/none"
check_train --resume ""

# Sweep and report flags.
for args in "--algos sac,,td3 --envs pendulum --seeds 1" "--algos sac --envs pendulum --seeds 3-1" \
            "--algos sac --envs pendulum --seeds x" "--algos nope --envs pendulum --seeds 1" \
            "--algos sac --envs nope --seeds 1" "--algos sac --envs pendulum --seeds 1 --set x" \
            "--algos sac --envs pendulum --seeds 1 --set training.gamma=2" \
            "--algos sac --envs pendulum --seeds 1 --jobs 0" \
            "--algos sac --envs pendulum --seeds 1 --threads-per-run 0" \
            "--algos sac --envs pendulum --seeds 1 --executor slurm --time x --dry-run" \
            "--status $tmp/none"; do
  # shellcheck disable=SC2086
  check "$pbac" sweep $args --out "$tmp/sweeps/y"
done
check "$pbac" report "$tmp/none" --out "$tmp/report"
check "$pbac" report "$tmp" --out "$tmp/report" --score-range pendulum=1:0
check "$pbac" report "$tmp" --out "$tmp/report" --reps 0
check "$pbac" report "$tmp" --out "$tmp/report" --groups nosuchgroup
check "$pbac" report "$tmp" --out "$tmp/report" --groups ,

# A real run folder, then damaged copies of its files for eval/export/resume.
check_train --model.name sac --training.max_steps 40 --training.eval_frequency 40 --seed 7
run=$(ls -d "$tmp"/runs/pendulum/sac/seed_007/* 2>/dev/null | head -1)
[ -s "$run/final_model.safetensors" ] || { echo "FAIL: the reference run did not train"; failures=$((failures + 1)); }
for file in config.json final_model.safetensors metrics.jsonl; do
  for damage in truncate empty junk; do
    copy="$tmp/damaged-$file-$damage"
    rm -rf "$copy" && cp -r "$run" "$copy"
    case "$damage" in
      truncate) head -c 100 "$run/$file" > "$copy/$file" ;;
      empty) : > "$copy/$file" ;;
      junk) head -c 2000 /dev/urandom > "$copy/$file" ;;
    esac
    check "$pbac" eval --run "$copy"
    check "$pbac" export --run "$copy" --out "$tmp/export.safetensors"
    check "$pbac" train --resume "$copy" --training.max_steps 80
  done
done
for args in "--episodes 0" "--episodes x" "--threads 0" "--threads 99999" "--seed -1" \
            "--checkpoint nope" "--checkpoint $tmp" "--checkpoint $tmp/junk.toml"; do
  # shellcheck disable=SC2086
  check "$pbac" eval --run "$run" $args
done

# Other subcommands.
check "$pbac" rollout --env nope
check "$pbac" rollout --steps -5
check "$pbac" rollout --num-envs 0
check "$pbac" no-such-command
check "$pbac" train --log-level loud
for args in "--bench nope" "--bench update --num-critics 2,,5" "--bench update --batch-size=32,32" \
            "--bench update --width 0" "--bench update --num-critics abc" \
            "--bench update --threads 100000" "--bench update --width 1000000000"; do
  # shellcheck disable=SC2086
  check "$bench" sweep $args --repetitions 1 --min-time 0.01 --warmup 0 --out "$tmp/bench"
done

echo "bad_input_table_test: $checked inputs, $failures failures"
[ "$failures" -eq 0 ]
