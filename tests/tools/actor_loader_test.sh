#!/usr/bin/env bash
# tools/pbac_actor.py against pbac itself. For every algorithm, on pendulum (1 action) and
# reacher-easy (2 actions), a tiny run is trained; `pbac eval --run DIR --observations obs.csv`
# and the loader (numpy only, /usr/bin/python3: Debian's python3-numpy) must give the same
# actions on random observations to float32 rounding (max |diff| <= 1e-5), from the run's
# final_model.safetensors and from `pbac export`. The check can fail: a weight file perturbed
# (with valid checksums) gives other actions, and pbac on that file agrees with the loader again
# (including the 0.9999 clamp of saturated deterministic heads). The loader refuses a flipped
# data or header byte, a truncated file and non-finite weights; stochastic evaluation actions
# are refused (exit 3). `pbac eval --observations` refuses bad rows and missing files (exit 2)
# with one line naming the file and the row.
# Usage: actor_loader_test.sh PATH_TO_PBAC SOURCE_DIR
set -u
pbac="$1"
src="$2"
py=/usr/bin/python3
loader="$src/tools/pbac_actor.py"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
start_s=$(date +%s)

tiny=(--total-timesteps 600 --training.warmup_steps 300 --training.eval_frequency 600
      --training.eval_episodes 1 --model.actor_hidden_dim 16 --model.critic_hidden_dim 16
      --training.batch_size 32 --no-logging.progress --system.threads 1)

# train <label> <env> <args...>: trains into $tmp/runs/<label> and prints the run folder, or
# prints why not and fails (it runs in a subshell: the caller counts the failure).
train() {
  local label=$1 env=$2; shift 2
  if ! "$pbac" train --env-id "$env" "${tiny[@]}" --logging.result_path "$tmp/runs/$label" "$@" \
       >"$tmp/$label.train" 2>&1; then
    echo "pbac train $label: $(tail -2 "$tmp/$label.train")"
    return 1
  fi
  ls -d "$tmp/runs/$label/$env"/*/seed_001/* | head -1
}

# max_diff <a.csv> <b.csv>: the largest |a - b| over two CSVs of numbers of the same shape,
# "shape" if their shapes differ or they are empty.
max_diff() {
  awk -F, 'NR == FNR { rows1++; cols[FNR] = NF; for (i = 1; i <= NF; i++) a[FNR, i] = $i; next }
           { rows2++; if (cols[FNR] != NF) bad = 1
             for (i = 1; i <= NF; i++) { d = a[FNR, i] - $i; if (d < 0) d = -d; if (d > m) m = d } }
           END { if (bad || rows1 != rows2 || rows1 == 0) print "shape"; else printf "%.3g\n", m }' \
    "$1" "$2"
}

# within <value> <bound>: value is a number <= bound; above <value> <bound>: a number > bound.
within() { awk -v d="$1" -v b="$2" 'BEGIN { exit !(d ~ /^[0-9.eE+-]+$/ && d + 0 <= b + 0) }'; }
above() { awk -v d="$1" -v b="$2" 'BEGIN { exit !(d ~ /^[0-9.eE+-]+$/ && d + 0 > b + 0) }'; }

# perturb <in> <out> <tensor> <delta>: adds delta to every element of a tensor and rewrites its
# checksum and the header's, so that the file is valid (pbac loads it) but holds other weights.
perturb() {
  "$py" - "$@" <<'EOF'
import json, sys, zlib, numpy as np
src, dst, name, delta = sys.argv[1:5]
raw = bytearray(open(src, "rb").read())
n = int.from_bytes(raw[:8], "little")
header = json.loads(raw[8:8 + n])
begin, end = (8 + n + o for o in header[name]["data_offsets"])
values = (np.frombuffer(bytes(raw[begin:end]), "<f4") + np.float32(float(delta))).astype("<f4")
raw[begin:end] = values.tobytes()
key = f'"pbac_crc32.{name}":"'.encode()
text = bytes(raw[8:8 + n])
at = text.index(key) + len(key)
text = text[:at] + f"{zlib.crc32(values.tobytes()):08x}".encode() + text[at + 8:]
needle = b'"pbac_header_crc32":"'
at = text.index(needle) + len(needle)
text = text[:at] + b"00000000" + text[at + 8:]
text = text[:at] + f"{zlib.crc32(text):08x}".encode() + text[at + 8:]
raw[8:8 + n] = text
open(dst, "wb").write(raw)
EOF
}

# Random observations: 48 rows N(0, 2^2), 8 rows N(0, 30^2) (saturating), one row of zeros,
# written with 9 significant digits; the same file goes to pbac and to the loader.
for spec in pendulum:3 reacher-easy:6; do
  "$py" - "$tmp/obs_${spec%%:*}.csv" "${spec##*:}" <<'EOF'
import sys, numpy as np
rng = np.random.default_rng(17)
d = int(sys.argv[2])
obs = np.concatenate([rng.normal(0, 2, (48, d)), rng.normal(0, 30, (8, d)), np.zeros((1, d))])
with open(sys.argv[1], "w") as f:
    for row in obs.astype(np.float32):
        f.write(",".join(format(float(v), ".9g") for v in row) + "\n")
EOF
done

# compare <label> <run> <env>: pbac eval vs the loader on final_model (and, for reacher-easy,
# on the `pbac export` file, whose actions must be the same text).
compare() {
  local label=$1 run=$2 env=$3 obs="$tmp/obs_$3.csv"
  if ! "$pbac" eval --run "$run" --observations "$obs" >"$tmp/$label.pbac" 2>"$tmp/$label.err"; then
    fail "pbac eval --observations $label: $(cat "$tmp/$label.err")"; return
  fi
  if ! "$py" "$loader" "$run/final_model.safetensors" "$obs" >"$tmp/$label.py" 2>"$tmp/$label.err"; then
    fail "pbac_actor.py $label: $(cat "$tmp/$label.err")"; return
  fi
  if [ "$env" = reacher-easy ]; then
    "$pbac" export --run "$run" --out "$tmp/$label.export.safetensors" >/dev/null 2>&1 \
      && "$py" "$loader" "$tmp/$label.export.safetensors" "$obs" >"$tmp/$label.export.py" 2>&1 \
      && cmp -s "$tmp/$label.py" "$tmp/$label.export.py" \
      || fail "$label: the loader's actions from pbac export differ from final_model's"
  fi
  local rows; rows=$(wc -l <"$obs")
  [ "$(wc -l <"$tmp/$label.pbac")" -eq "$rows" ] || fail "$label: pbac printed $(wc -l <"$tmp/$label.pbac") rows for $rows"
  local d; d=$(max_diff "$tmp/$label.pbac" "$tmp/$label.py")
  echo "$label: $rows rows, max |pbac - loader| = $d"
  within "$d" 1e-5 || fail "$label: pbac eval and the loader differ by $d (> 1e-5)"
}

declare -A runs
for env in pendulum reacher-easy; do
  for algo in pbac sac redq td3 drnd bootdqnp ben sunrise; do
    case $algo in
      sunrise) extra=(--model.num_members 3) ;;
      redq) extra=(--model.num_critics 3 --training.updates_per_step 1) ;;
      drnd) extra=(--model.num_critics 2 --model.bonus_targets 3 --model.bonus_hidden_dim 16) ;;
      *) extra=(--model.num_critics 3) ;;
    esac
    # Other topologies than the defaults: 1, 2 and 4 Linear layers, relu with LayerNorm.
    [ "$algo/$env" = pbac/pendulum ] && extra+=(--model.actor_num_layers 2)
    [ "$algo/$env" = td3/reacher-easy ] && extra+=(--model.actor_num_layers 4 --model.actor_layer_norm)
    [ "$algo/$env" = sac/pendulum ] && extra+=(--model.actor_layer_norm)
    [ "$algo/$env" = ben/pendulum ] && extra+=(--model.actor_num_layers 1)
    run=$(train "$algo-$env" "$env" --model.name "$algo" "${extra[@]}") || { fail "$run"; continue; }
    runs[$algo-$env]=$run
    compare "$algo-$env" "$run" "$env"
  done
done
# PBAC with deterministic heads (PAC): its evaluation is noise-free whatever eval_action says.
if run=$(train pbacdet-reacher-easy reacher-easy --model.name pbac --model.actor_kind det \
         --model.num_critics 2 --model.eval_action mean_of_one_sample_per_head); then
  compare pbacdet-reacher-easy "$run" reacher-easy
else
  fail "$run"
fi

# The comparison can fail: perturbed weights (valid checksums) give other actions, and pbac
# reading the perturbed file agrees with the loader again. bootdqnp's +10 saturates every head:
# both must give the 0.9999 clamp (tanh alone would be 1 - 4e-9).
for spec in pbac-reacher-easy:actor.2.bias:0.25 bootdqnp-reacher-easy:actor.2.bias:10; do
  IFS=: read -r label tensor delta <<<"$spec"
  run=${runs[$label]:-}
  [ -n "$run" ] || continue
  obs="$tmp/obs_reacher-easy.csv"
  cp -r "$run" "$tmp/perturbed"
  perturb "$run/final_model.safetensors" "$tmp/perturbed/final_model.safetensors" "$tensor" "$delta"
  "$py" "$loader" "$tmp/perturbed/final_model.safetensors" "$obs" >"$tmp/perturbed.py" \
    || fail "$label: the loader refused the perturbed (valid) file"
  d=$(max_diff "$tmp/$label.pbac" "$tmp/perturbed.py")
  echo "$label with $tensor + $delta: max |pbac(original) - loader(perturbed)| = $d"
  above "$d" 1e-3 || fail "$label: perturbed weights give the same actions (the check cannot fail)"
  "$pbac" eval --run "$tmp/perturbed" --observations "$obs" >"$tmp/perturbed.pbac" 2>/dev/null \
    || fail "$label: pbac eval refused the perturbed (valid) file"
  d=$(max_diff "$tmp/perturbed.pbac" "$tmp/perturbed.py")
  echo "$label with $tensor + $delta: max |pbac - loader| = $d"
  within "$d" 1e-5 || fail "$label perturbed: pbac eval and the loader differ by $d"
  if [ "$label" = bootdqnp-reacher-easy ]; then
    "$py" -c "import sys, numpy as np; a = np.loadtxt(sys.argv[1], delimiter=',').astype(np.float32); sys.exit(0 if np.all(a == np.float32(0.9999)) else 1)" \
      "$tmp/perturbed.pbac" || fail "bootdqnp saturated: pbac's actions are not all 0.9999"
  fi
  rm -rf "$tmp/perturbed"
done

# The torch.nn.Module path (--torch) where PyTorch is importable; elsewhere a clear refusal.
if "$py" -c "import torch" 2>/dev/null; then
  for label in pbac-reacher-easy sunrise-reacher-easy bootdqnp-reacher-easy td3-reacher-easy; do
    run=${runs[$label]:-}
    [ -n "$run" ] || continue
    "$py" "$loader" "$run/final_model.safetensors" "$tmp/obs_reacher-easy.csv" --torch \
      >"$tmp/$label.torch" 2>&1 || fail "$label --torch: $(cat "$tmp/$label.torch")"
    d=$(max_diff "$tmp/$label.pbac" "$tmp/$label.torch")
    echo "$label: max |pbac - loader --torch| = $d"
    within "$d" 1e-5 || fail "$label: pbac eval and the torch module differ by $d (> 1e-5)"
  done
elif [ -n "${runs[pbac-reacher-easy]:-}" ]; then
  err=$("$py" "$loader" "${runs[pbac-reacher-easy]}/final_model.safetensors" \
        "$tmp/obs_reacher-easy.csv" --torch 2>&1 >/dev/null); rc=$?
  [ "$rc" -eq 2 ] && grep -qF "PyTorch is not importable" <<<"$err" \
    || fail "--torch without PyTorch: exit $rc, $err"
  echo "torch: not importable here; --torch refused (exit 2)"
fi

# expect_loader <exit code> <text in stderr> <args...>: the loader's refusal, on one line.
expect_loader() {
  local want_rc=$1 want_text=$2; shift 2
  local err rc
  err=$("$py" "$loader" "$@" 2>&1 >/dev/null); rc=$?
  if [ "$rc" -ne "$want_rc" ] || ! grep -qF -- "$want_text" <<<"$err"; then
    fail "pbac_actor.py $*: exit $rc (want $want_rc), stderr: $err"
  elif [ "$(wc -l <<<"$err")" -ne 1 ]; then
    fail "pbac_actor.py $*: message is not one line: $err"
  fi
}

run=${runs[pbac-reacher-easy]:-}
if [ -n "$run" ]; then
  model="$run/final_model.safetensors"
  obs="$tmp/obs_reacher-easy.csv"
  # A flipped byte in actor.0.weight's data, then one in the header's format_version value.
  "$py" - "$model" "$tmp/flipped_data.safetensors" "$tmp/flipped_header.safetensors" <<'EOF'
import json, sys
raw = open(sys.argv[1], "rb").read()
n = int.from_bytes(raw[:8], "little")
begin = 8 + n + json.loads(raw[8:8 + n])["actor.0.weight"]["data_offsets"][0]
data = bytearray(raw); data[begin + 5] ^= 0x10
open(sys.argv[2], "wb").write(data)
at = raw.index(b"pbac-safetensors-1")
header = bytearray(raw); header[at + 3] ^= 0x01
open(sys.argv[3], "wb").write(header)
EOF
  expect_loader 3 "tensor 'actor.0.weight': checksum mismatch" "$tmp/flipped_data.safetensors" "$obs"
  expect_loader 3 "header checksum mismatch" "$tmp/flipped_header.safetensors" "$obs"
  head -c 200 "$model" >"$tmp/truncated.safetensors"
  expect_loader 3 "truncated or not a safetensors file" "$tmp/truncated.safetensors" "$obs"
  perturb "$model" "$tmp/inf.safetensors" actor.1.weight inf
  expect_loader 5 "tensor 'actor.1.weight' holds inf at element 0 (row 0, column 0)" "$tmp/inf.safetensors" "$obs"
  expect_loader 3 "cannot open safetensors file" "$tmp/missing.safetensors" "$obs"
  # The loader's observation rules are pbac's.
  printf '1,2,3\n' >"$tmp/short.csv"
  expect_loader 2 "short.csv: row 1 has 3 values, expected obs_dim = 6" "$model" "$tmp/short.csv"
  printf '1,2,3,4,5,6\n1,2,3,nan,5,6\n' >"$tmp/nan6.csv"
  expect_loader 2 "nan6.csv: row 2: value 4 'nan' is not finite" "$model" "$tmp/nan6.csv"
  expect_loader 3 "missing.csv: cannot read observations" "$model" "$tmp/missing.csv"
fi

# Stochastic evaluation actions (random samples of pbac's noise streams) are refused.
if run=$(train sac-sample pendulum --model.name sac --model.eval_action sample_mean); then
  expect_loader 3 "eval_action \"sample_mean\" of this sac model averages random samples" \
    "$run/final_model.safetensors" "$tmp/obs_pendulum.csv"
else
  fail "$run"
fi
if run=$(train pbac-sampled pendulum --model.name pbac --model.num_critics 2 \
         --model.eval_action mean_of_head_eval_actions); then
  expect_loader 3 "eval_action \"mean_of_head_eval_actions\" of this pbac model" \
    "$run/final_model.safetensors" "$tmp/obs_pendulum.csv"
else
  fail "$run"
fi

# pbac eval --observations: bad rows and missing files (exit 2), one line each,
# before any model is loaded (nothing else on stderr).
expect() {  # expect <exit code> <text in stderr> <args...>
  local want_rc=$1 want_text=$2; shift 2
  local err rc
  err=$("$pbac" "$@" 2>&1 >/dev/null); rc=$?
  if [ "$rc" -ne "$want_rc" ] || ! grep -qF -- "$want_text" <<<"$err"; then
    fail "pbac $*: exit $rc (want $want_rc), stderr: $err"
  elif [ "$(wc -l <<<"$err")" -ne 1 ]; then
    fail "pbac $*: message is not one line: $err"
  fi
}
run=${runs[sac-pendulum]:-}
if [ -n "$run" ]; then
  printf '0.1,0.2,0.3\n0.1,0.2\n' >"$tmp/count.csv"
  expect 2 "count.csv: row 2 has 2 values, expected obs_dim = 3 comma-separated numbers" \
    eval --run "$run" --observations "$tmp/count.csv"
  printf '0.1,0.2,0.3\n\n1,NaN,3\n' >"$tmp/nan.csv"
  expect 2 "nan.csv: row 3: value 2 'NaN' is not finite (expected 3 finite comma-separated numbers per row)" \
    eval --run "$run" --observations "$tmp/nan.csv"
  printf 'theta,cos,sin\n' >"$tmp/header.csv"
  expect 2 "header.csv: row 1: value 1 'theta' is not a number" eval --run "$run" --observations "$tmp/header.csv"
  printf '1,2,1e39\n' >"$tmp/big.csv"
  expect 2 "big.csv: row 1: value 3 '1e39' is out of the float range" eval --run "$run" --observations "$tmp/big.csv"
  : >"$tmp/empty.csv"
  expect 2 "empty.csv: no observation rows" eval --run "$run" --observations "$tmp/empty.csv"
  expect 2 "missing.csv: cannot read observations: No such file or directory" \
    eval --run "$run" --observations "$tmp/missing.csv"
  expect 2 "cannot read observations: it is a folder" eval --run "$run" --observations "$tmp"
  # Blank lines, spaces, '+', '\r\n' and a missing final newline are accepted: 2 rows out.
  printf ' 0.5 , -1e-1,+2\r\n\n.25,3.,0' >"$tmp/loose.csv"
  out=$("$pbac" eval --run "$run" --observations "$tmp/loose.csv" 2>/dev/null) \
    && [ "$(wc -l <<<"$out")" -eq 2 ] || fail "pbac eval --observations loose.csv: $out"
  "$py" "$loader" "$run/final_model.safetensors" "$tmp/loose.csv" >"$tmp/loose.py" 2>&1 \
    && within "$(max_diff <(echo "$out") "$tmp/loose.py")" 1e-5 \
    || fail "loose.csv: the loader disagrees with pbac: $out vs $(cat "$tmp/loose.py")"
fi

echo "actor_loader_test: $(( $(date +%s) - start_s )) s"
if [ "$failures" -ne 0 ]; then
  echo "actor_loader_test: $failures failure(s)"
  exit 1
fi
echo "actor_loader_test: ok"
