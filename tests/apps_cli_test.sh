#!/usr/bin/env bash
# The pbac command line as a user runs it: exit codes and one-line messages for bad input, and
# `pbac envs --json`; train -> eval -> export, a damaged final model, an unfinished run's
# checkpoint, --resume auto on a finished run, the provenance in config.json.
# Usage: apps_cli_test.sh PATH_TO_PBAC [SOURCE_DIR]
set -u
pbac="$1"
src="${2:-}"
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
expect 2 "got \"sacc\"; did you mean sac?" train --model.name sacc
expect 2 "model.bootstrap_rate is a key of pbac, bootdqnp, ben, not of model.name = sac" \
  train --model.name sac --model.bootstrap_rate 0.1

# Every algorithm is listed, and --help-keys shows the chosen one's keys and defaults.
algorithms=$("$pbac" algorithms)
for a in pbac sac redq td3 drnd bootdqnp ben sunrise; do
  grep -q "^$a " <<<"$algorithms" || { echo "FAIL: pbac algorithms lacks $a"; failures=$((failures + 1)); }
done
"$pbac" train --model.name redq --help-keys | grep -qF -- '--training.updates_per_step NUM' \
  && "$pbac" train --model.name redq --help-keys | grep -F -- '--training.updates_per_step' | grep -qF '(default 20' \
  || { echo "FAIL: redq --help-keys: updates_per_step default 20"; failures=$((failures + 1)); }

# pbac train --help (and -h): usage, the sections, keys with the registered defaults (those of
# --help-keys), the train-only flags and the pointer to --help-keys; exit 0.
help=$("$pbac" train --help 2>&1); rc=$?
[ "$rc" = 0 ] || { echo "FAIL: pbac train --help: exit $rc"; failures=$((failures + 1)); }
keys=$("$pbac" train --help-keys)
for want in "Usage: pbac train" "[env]" "[training]" "[system]" "[logging]" "[model]" "--config FILE.toml" \
            "--resume auto|never|PATH" "--overwrite" "--no-space-check" "Every key: pbac train --help-keys" \
            "--model.name NAME --help-keys" "(default 1000000; >= 1)"; do
  grep -qF -- "$want" <<<"$help" || { echo "FAIL: pbac train --help lacks '$want'"; failures=$((failures + 1)); }
done
for key in training.max_steps system.seed system.threads logging.result_path; do
  # (a --help row may wrap onto the next lines)
  in_help=$(grep -A2 -F -- "--$key " <<<"$help" | tr -s ' \n' ' ' | grep -o '(default [^;)]*' | head -1)
  in_keys=$(grep -F -- "--$key " <<<"$keys" | grep -o '(default [^;)]*')
  [ -n "$in_help" ] && [ "$in_help" = "$in_keys" ] \
    || { echo "FAIL: train --help: $key '$in_help', --help-keys '$in_keys'"; failures=$((failures + 1)); }
done
"$pbac" train -h | grep -qF "Usage: pbac train" || { echo "FAIL: pbac train -h"; failures=$((failures + 1)); }
# system.threads: the range the help states is the one enforced (max accepted: the run goes on to
# fail at a later check, so nothing trains; max + 1 refused with that range).
max=$(grep -F -- '--system.threads ' <<<"$keys" | sed -n 's/.*in \[1, \([0-9]*\)\].*/\1/p')
if [ -n "$max" ] && grep -A2 -F -- '--system.threads ' <<<"$help" | tr -s ' \n' ' ' | grep -qF "in [1, $max]"; then
  expect 2 "training.batch_size = 256: expected at most training.buffer_size" \
    train --system.threads "$max" --training.buffer_size 1
  expect 2 "--system.threads: expected an integer in [1, $max], got $((max + 1))" \
    train --system.threads $((max + 1)) --training.buffer_size 1
else
  echo "FAIL: system.threads: no range [1, N] in --help-keys, or another in --help"; failures=$((failures + 1))
fi

# Progress lines on a log file: the phases, "step N/M (P%), X steps/s, PHASE, ETA ..." (read by
# pbac sweep), never "0 steps/s" or "ETA 0 s" for a rate not known.
"$pbac" train --env-id pendulum --total-timesteps 1200 --training.warmup_steps 400 \
  --training.eval_frequency 600 --training.eval_episodes 1 --model.num_critics 2 \
  --model.actor_hidden_dim 16 --model.critic_hidden_dim 16 --training.batch_size 32 \
  --logging.result_path "$tmp/progress" --logging.progress_every_s 0.05 >/dev/null 2>"$tmp/progress.err" \
  || { echo "FAIL: train with progress: $(tail -3 "$tmp/progress.err")"; failures=$((failures + 1)); }
grep '^step ' "$tmp/progress.err" >"$tmp/progress.lines"
for phase in warm-up learning evaluation; do
  grep -q ", $phase, ETA " "$tmp/progress.lines" || { echo "FAIL: no $phase progress line"; failures=$((failures + 1)); }
done
if grep -vE '^step [0-9]+/1200 \([0-9]+%\), (--|[0-9.e+-]+) steps/s, (warm-up|learning|evaluation), ETA (--|[0-9]+:[0-9]{2}:[0-9]{2})(, last eval -?[0-9.]+)?$' "$tmp/progress.lines" \
   || grep -qE ' 0 steps/s|ETA 0 s' "$tmp/progress.lines" || [ ! -s "$tmp/progress.lines" ]; then
  echo "FAIL: progress lines: $(cat "$tmp/progress.lines")"; failures=$((failures + 1))
fi

json=$("$pbac" envs --json) || { echo "FAIL: pbac envs --json"; failures=$((failures + 1)); }
# Every task with its dims (environments.md §15).
table=$("$pbac" envs)
for row in hopper:11:3 hopper-sparse:11:3 hopper-verysparse:11:3 walker2d:17:6 walker2d-sparse:17:6 \
           halfcheetah:17:6 halfcheetah-sparse:17:6 ant:105:8 ant-sparse:105:8 ant-verysparse:105:8 \
           humanoid:348:17 humanoid-sparse:348:17 humanoid-verysparse:348:17 cartpole-swingup:5:1 \
           cartpole-swingup_sparse:5:1 ball_in_cup-catch:8:2 reacher-easy:6:2 reacher-hard:6:2 \
           pendulum:3:1 metaworld-reach:39:4 metaworld-drawer-close:39:4 \
           metaworld-drawer-open:39:4; do
  IFS=: read -r id obs act <<<"$row"
  [ "$(awk -v id="$id" '$1 == id {print $2 ":" $3}' <<<"$table")" = "$obs:$act" ] \
    || { echo "FAIL: pbac envs: $row"; failures=$((failures + 1)); }
  grep -qF "\"id\": \"$id\"" <<<"$json" || { echo "FAIL: envs --json lacks $id"; failures=$((failures + 1)); }
done

# train -> run folder -> eval -> export, end to end on a tiny configuration.
"$pbac" train --env-id cartpole-swingup --total-timesteps 1500 --training.warmup_steps 500 \
  --training.eval_frequency 1500 --training.eval_episodes 2 --model.num_critics 3 \
  --model.actor_hidden_dim 16 --model.critic_hidden_dim 16 --training.batch_size 32 \
  --logging.result_path "$tmp/runs" --no-logging.progress >"$tmp/train.out" 2>&1 \
  || { echo "FAIL: pbac train: $(tail -3 "$tmp/train.out")"; failures=$((failures + 1)); }
run=$(ls -d "$tmp"/runs/cartpole-swingup/pbac/seed_001/* 2>/dev/null | head -1)
for f in config.json metrics.jsonl timing.jsonl eval.csv episodes.csv summary.json final_model.safetensors; do
  [ -s "$run/$f" ] || { echo "FAIL: run folder lacks $f"; failures=$((failures + 1)); }
done
eval1=$("$pbac" eval --run "$run" | grep mean_return) && eval2=$("$pbac" eval --run "$run" --threads 1 | grep mean_return) \
  && [ "$eval1" = "$eval2" ] || { echo "FAIL: pbac eval not reproducible: $eval1 vs $eval2"; failures=$((failures + 1)); }
"$pbac" export --run "$run" --out "$tmp/model.safetensors" >/dev/null && [ -s "$tmp/model.safetensors" ] \
  || { echo "FAIL: pbac export"; failures=$((failures + 1)); }
# A baseline through the same run folder, eval and export (SUNRISE: masks in the replay).
"$pbac" train --model.name sunrise --env-id pendulum --total-timesteps 600 --training.warmup_steps 300 \
  --training.eval_frequency 600 --training.eval_episodes 2 --model.actor_hidden_dim 16 \
  --model.critic_hidden_dim 16 --training.batch_size 32 --logging.result_path "$tmp/runs" \
  --no-logging.progress >"$tmp/train2.out" 2>&1 \
  || { echo "FAIL: pbac train sunrise: $(tail -3 "$tmp/train2.out")"; failures=$((failures + 1)); }
run2=$(ls -d "$tmp"/runs/pendulum/sunrise/seed_001/* 2>/dev/null | head -1)
[ -s "$run2/final_model.safetensors" ] && "$pbac" eval --run "$run2" | grep -q mean_return \
  || { echo "FAIL: sunrise run folder / eval"; failures=$((failures + 1)); }
expect 3 "cannot read the run's config" eval --run "$tmp/no-such-run"
expect 2 "unknown subcommand 'trian' (did you mean train?); the subcommands are envs, algorithms" trian
expect 2 "--episodes = 0: expected an integer in [1, 1000]" eval --run "$run2" --episodes 0
expect 2 "--threads = 0: expected an integer in [1," eval --run "$run2" --threads 0
expect 2 "--checkpoint $tmp/nope: no such file" eval --run "$run2" --checkpoint "$tmp/nope"
"$pbac" eval --run "$run2" --seed 7 --episodes 2 >"$tmp/eval.json" 2>"$tmp/eval.err" \
  && grep -q '"seed": 7' "$tmp/eval.json" && grep -q "pbac eval: using final model $run2/final_model.safetensors" "$tmp/eval.err" \
  || { echo "FAIL: eval --seed: $(cat "$tmp/eval.json" "$tmp/eval.err")"; failures=$((failures + 1)); }

# The provenance names the command line and the source commit.
python3 - "$run/config.json" "$src" <<'PY' || { echo "FAIL: provenance"; failures=$((failures + 1)); }
import json, subprocess, sys
p = json.load(open(sys.argv[1]))["provenance"]
assert " train --env-id cartpole-swingup --total-timesteps 1500 " in p["command_line"], p["command_line"]
if sys.argv[2]:
    head = subprocess.run(["git", "-C", sys.argv[2], "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:
        assert p["git"]["commit"] == head.stdout.strip(), (p["git"], head.stdout)
        assert isinstance(p["git"]["dirty"], bool)
PY

# --resume auto on a finished run: nothing to do, and no new folder.
"$pbac" train --model.name sunrise --env-id pendulum --total-timesteps 600 --training.warmup_steps 300 \
  --training.eval_frequency 600 --training.eval_episodes 2 --model.actor_hidden_dim 16 \
  --model.critic_hidden_dim 16 --training.batch_size 32 --logging.result_path "$tmp/runs" \
  --no-logging.progress --resume auto >/dev/null 2>"$tmp/again.err"; rc=$?
[ "$rc" = 0 ] && grep -q "is finished (600 env steps)" "$tmp/again.err" \
  && [ "$(ls "$tmp"/runs/pendulum/sunrise/seed_001 | wc -l)" = 1 ] \
  || { echo "FAIL: --resume auto on a finished run: exit $rc: $(cat "$tmp/again.err")"; failures=$((failures + 1)); }

# A flipped bit in an actor weight of the final model: refused, naming the tensor.
cp "$run2/final_model.safetensors" "$tmp/final.bak"
tensor=$(python3 - "$run2/final_model.safetensors" <<'PY'
import json, struct, sys
data = bytearray(open(sys.argv[1], "rb").read())
n = struct.unpack("<Q", data[:8])[0]
name = next(k for k in json.loads(data[8:8 + n]) if k.startswith("actor.") and k.endswith(".weight"))
begin = json.loads(data[8:8 + n])[name]["data_offsets"][0]
data[8 + n + begin + 2] ^= 0x10
open(sys.argv[1], "wb").write(data)
print(name)
PY
)
expect 3 "tensor '$tensor': checksum mismatch" eval --run "$run2"
# An unfinished run (no final model): eval and export take its newest checkpoint and say so;
# with no checkpoint either, it is reported as unfinished.
rm "$run2/final_model.safetensors"
"$pbac" eval --run "$run2" --episodes 2 >"$tmp/eval2.json" 2>"$tmp/eval2.err" \
  && grep -q "using checkpoint $run2/checkpoints/ckpt_000000000600.pbac" "$tmp/eval2.err" \
  || { echo "FAIL: eval of an unfinished run: $(cat "$tmp/eval2.err")"; failures=$((failures + 1)); }
cp "$tmp/final.bak" "$run2/final_model.safetensors"
"$pbac" eval --run "$run2" --episodes 2 >"$tmp/eval3.json" 2>/dev/null
cmp -s <(grep -v '"model"' "$tmp/eval2.json") <(grep -v '"model"' "$tmp/eval3.json") \
  || { echo "FAIL: the final checkpoint and the final model evaluate differently"; failures=$((failures + 1)); }
"$pbac" export --run "$run2" --checkpoint latest --out "$tmp/from_ckpt.safetensors" >/dev/null 2>"$tmp/export.err" \
  && grep -q "using checkpoint" "$tmp/export.err" && [ -s "$tmp/from_ckpt.safetensors" ] \
  || { echo "FAIL: export --checkpoint latest: $(cat "$tmp/export.err")"; failures=$((failures + 1)); }
rm -r "$run2/checkpoints" "$run2/final_model.safetensors"
expect 3 "is unfinished: it has no final_model.safetensors and no valid checkpoint" eval --run "$run2"
expect 3 "is unfinished" export --run "$run2"
printf 'junk' > "$run/final_model.safetensors"
expect 3 "final_model.safetensors" eval --run "$run"

# A user's model file is recorded by content: eval, export and --resume refuse a changed one
# (exit 3, both hashes) unless --allow-changed-model, which warns.
if [ -n "$src" ]; then
  cp "$src/vecenv/models/cartpole.xml" "$tmp/cartpole.xml"
  model_run=(--env-id cartpole-swingup --env.model_file "$tmp/cartpole.xml" --training.warmup_steps 300
             --training.eval_frequency 600 --training.eval_episodes 1 --model.actor_hidden_dim 8
             --model.critic_hidden_dim 8 --training.batch_size 16 --logging.result_path "$tmp/model_runs"
             --no-logging.progress)
  "$pbac" train "${model_run[@]}" --total-timesteps 600 >/dev/null 2>&1 \
    || { echo "FAIL: train with --env.model_file"; failures=$((failures + 1)); }
  mrun=$(ls -d "$tmp"/model_runs/cartpole-swingup/pbac/seed_001/* | head -1)
  sha=$(sha256sum "$tmp/cartpole.xml" | cut -d' ' -f1)
  grep -q "\"sha256\": \"$sha\"" "$mrun/config.json" \
    || { echo "FAIL: config.json lacks the model file's sha256 $sha"; failures=$((failures + 1)); }
  "$pbac" eval --run "$mrun" >/dev/null 2>&1 || { echo "FAIL: eval of an unchanged model file"; failures=$((failures + 1)); }
  echo '<!-- edited -->' >> "$tmp/cartpole.xml"
  new_sha=$(sha256sum "$tmp/cartpole.xml" | cut -d' ' -f1)
  expect 3 "sha256 $sha then; $(stat -c %s "$tmp/cartpole.xml") bytes, sha256 $new_sha now" eval --run "$mrun"
  expect 3 "changed since the run was trained" export --run "$mrun" --out "$tmp/m.safetensors"
  expect 3 "changed since the run was trained" train "${model_run[@]}" --total-timesteps 900 --resume auto
  "$pbac" eval --run "$mrun" --allow-changed-model >/dev/null 2>"$tmp/allow.err" \
    && grep -q "warning.*used anyway (--allow-changed-model)" "$tmp/allow.err" \
    || { echo "FAIL: eval --allow-changed-model: $(cat "$tmp/allow.err")"; failures=$((failures + 1)); }
  rm "$tmp/cartpole.xml"
  expect 3 "cannot read it" eval --run "$mrun" --allow-changed-model
fi
# An allocation that fails although the estimate fit the machine (here: a 400 MB address-space
# limit, 1.7 GB of critics) is "out of memory", exit 4, never an internal error.
err=$( (ulimit -v 400000; "$pbac" train --env-id hopper --total-timesteps 600 --training.warmup_steps 300 \
        --model.critic_hidden_dim 2048 --logging.result_path "$tmp/oom" --no-logging.progress \
        --no-space-check) 2>&1 >/dev/null); rc=$?
[ "$rc" -eq 4 ] && grep -q "^pbac: out of memory: an allocation failed" <<<"$err" \
  || { echo "FAIL: a failed allocation: exit $rc: $err"; failures=$((failures + 1)); }
if [ $failures -eq 0 ]; then echo "apps_cli_test: all passed"; else echo "apps_cli_test: $failures failed"; fi
exit $((failures > 0))
