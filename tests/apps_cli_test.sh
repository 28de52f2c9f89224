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

json=$("$pbac" envs --json) || { echo "FAIL: pbac envs --json"; failures=$((failures + 1)); }
# Every task with its dims (environments.md §15).
table=$("$pbac" envs)
for row in hopper:11:3 hopper-sparse:11:3 hopper-verysparse:11:3 walker2d:17:6 walker2d-sparse:17:6 \
           halfcheetah:17:6 halfcheetah-sparse:17:6 ant:105:8 ant-sparse:105:8 ant-verysparse:105:8 \
           humanoid:348:17 humanoid-sparse:348:17 humanoid-verysparse:348:17 cartpole-swingup:5:1 \
           cartpole-swingup_sparse:5:1 ball_in_cup-catch:8:2 reacher-easy:6:2 reacher-hard:6:2 \
           pendulum:3:1; do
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

if [ $failures -eq 0 ]; then echo "apps_cli_test: all passed"; else echo "apps_cli_test: $failures failed"; fi
exit $((failures > 0))
