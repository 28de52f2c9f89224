#!/usr/bin/env bash
# `pbac train` interrupted and resumed as a user does it (ecosystem.md §3.2 F1, F2, F4, F5, C6, C7,
# K6, L1, K1/K2 fallback): SIGTERM, SIGINT and SIGKILL at spread-out moments (some inside checkpoint
# writes: a checkpoint every 100 steps), then `--resume auto`. The finished run's metrics.jsonl,
# eval.csv and final checkpoint must be byte-identical to an uninterrupted run's.
# Usage: resume_test.sh PATH_TO_PBAC [KILL_POINTS]   (default 10; the opt-in label runs more)
set -u
pbac="$1"
points="${2:-10}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

common=(--env-id hopper --training.eval_frequency 1000 --training.eval_episodes 2
        --model.num_critics 3 --training.batch_size 32 --model.actor_hidden_dim 16
        --model.critic_hidden_dim 16 --training.buffer_size 5000 --logging.log_every_updates 50
        --logging.progress=false)
run=(--total-timesteps 3000 --training.warmup_steps 500)
args=("${common[@]}" "${run[@]}" --logging.checkpoint_every 100)
final=checkpoints/ckpt_000000003000.pbac

# The run folder under root <1>: the finished one where there is one. A run killed before its
# first checkpoint leaves a folder with nothing to resume, and --resume auto then starts a new
# run beside it (the newest by name only when the two did not start in the same second).
run_dir() {
  local d
  for d in "$1"/hopper/pbac/seed_001/*/; do
    if [ -f "$d/summary.json" ]; then echo "$d"; return; fi
  done
  ls -d "$1"/hopper/pbac/seed_001/*/ 2>/dev/null | head -1
}
same_as_reference() {  # same_as_reference <root> <what>
  local dir; dir=$(run_dir "$1")
  for f in metrics.jsonl eval.csv diagnostics.jsonl "$final"; do
    cmp -s "$ref/$f" "$dir/$f" || fail "$2: $f differs from the uninterrupted run"
  done
}

# Waits (at most 30 s) until the run under <root> is training: <n> checkpoint files written, or
# with n = 0 an update logged to metrics.jsonl. A signal sent next then finds its handlers
# installed and a checkpoint to fall back on, however loaded the machine is.
wait_for_training() {  # wait_for_training <root> <n>
  local root=$1 n=$2 i
  for ((i = 0; i < 1500; ++i)); do
    if [ "$n" -gt 0 ]; then
      [ "$(ls "$root"/hopper/pbac/seed_001/*/checkpoints/ckpt_*.pbac 2>/dev/null | wc -l)" -ge "$n" ] && return 0
    else
      [ "$(tail -n +2 "$root"/hopper/pbac/seed_001/*/metrics.jsonl 2>/dev/null | grep -c "\"losses/")" -ge 1 ] && return 0
    fi
    sleep 0.02
  done
  fail "the run under $root did not start training within 30 s"
}

"$pbac" train "${args[@]}" --logging.result_path "$tmp/ref" >/dev/null 2>&1 || fail "reference run"
ref=$(run_dir "$tmp/ref")
[ -f "$ref/$final" ] || fail "reference run has no final checkpoint"

# Kill points: signal and delay, spread over warm-up, training, evaluations and checkpoint writes.
signals=(TERM KILL INT KILL TERM KILL TERM KILL INT KILL)
for ((k = 0; k < points; ++k)); do
  sig=${signals[$((k % ${#signals[@]}))]}
  delay=$(awk -v k="$k" -v n="$points" 'BEGIN { printf "%.3f", 0.04 + 0.5 * k / n }')
  root="$tmp/kill_$k"
  "$pbac" train "${args[@]}" --logging.result_path "$root" --system.threads 2 >/dev/null 2>&1 &
  pid=$!
  sleep "$delay"
  kill "-$sig" "$pid" 2>/dev/null
  wait "$pid"; rc=$?
  case "$sig" in
    TERM) want=143 ;;
    INT) want=130 ;;
    KILL) want=137 ;;
  esac
  # A run that finished before the signal arrived exits 0: nothing to resume, still compared.
  if [ "$rc" -ne "$want" ] && [ "$rc" -ne 0 ]; then fail "SIG$sig after ${delay}s: exit $rc (want $want)"; fi
  if [ "$rc" -ne 0 ]; then
    "$pbac" train "${args[@]}" --logging.result_path "$root" --resume auto >"$tmp/resume.log" 2>&1 \
      || fail "resume after SIG$sig at ${delay}s: $(tail -1 "$tmp/resume.log")"
    if [ "$sig" != KILL ] || [ -n "$(ls "$(run_dir "$root")"/checkpoints/*.pbac 2>/dev/null)" ]; then
      grep -q "resuming" "$tmp/resume.log" || grep -q "starting a new run" "$tmp/resume.log" \
        || fail "resume after SIG$sig: no resume message"
    fi
  fi
  same_as_reference "$root" "SIG$sig after ${delay}s"
done

# K1/K2 at resume: the newest checkpoint truncated, the run goes on from the previous one.
root="$tmp/damaged"
"$pbac" train "${args[@]}" --logging.result_path "$root" >/dev/null 2>&1 &
pid=$!; wait_for_training "$root" 1; kill -TERM "$pid"; wait "$pid"
dir=$(run_dir "$root")
newest=$(ls "$dir"/checkpoints/ckpt_*.pbac | sort | tail -1)
truncate -s -7 "$newest"
"$pbac" train "${args[@]}" --logging.result_path "$root" --resume auto >"$tmp/damaged.log" 2>&1 \
  || fail "resume past a damaged checkpoint: $(tail -1 "$tmp/damaged.log")"
grep -q "skipping a damaged checkpoint: checkpoint .* is truncated" "$tmp/damaged.log" \
  || fail "no message about the damaged checkpoint: $(cat "$tmp/damaged.log")"
same_as_reference "$root" "resume past a truncated checkpoint"

# C7: resuming with a changed config is refused, naming the key; whitelisted keys may change.
err=$("$pbac" train "${args[@]}" --logging.result_path "$root" --resume "$dir" --training.gamma 0.9 2>&1 >/dev/null)
rc=$?
[ "$rc" -eq 2 ] && grep -q "training.gamma: the run has 0.99, this command 0.9" <<<"$err" \
  || fail "changed config: exit $rc, $err"

# C6: the same config started twice in one second lands in the same folder: refused.
mkdir -p "$tmp/c6"
"$pbac" train "${common[@]}" --total-timesteps 200 --training.warmup_steps 100 \
  --logging.result_path "$tmp/c6" >/dev/null 2>&1 &
"$pbac" train "${common[@]}" --total-timesteps 200 --training.warmup_steps 100 \
  --logging.result_path "$tmp/c6" >/dev/null 2>"$tmp/c6.err"; rc2=$?
wait
if [ "$(ls "$tmp/c6/hopper/pbac/seed_001" | wc -l)" -eq 1 ] && [ "$rc2" -ne 0 ]; then
  [ "$rc2" -eq 2 ] && grep -q "exists already; pass --resume auto" "$tmp/c6.err" \
    || fail "existing run folder: exit $rc2, $(cat "$tmp/c6.err")"
fi

# F1: the file-size limit hit while writing a checkpoint: exit 4, the earlier checkpoints and the
# metrics lines intact; with space back, --resume auto finishes identically.
root="$tmp/full_disk"
(ulimit -f 200; "$pbac" train "${common[@]}" "${run[@]}" --logging.checkpoint_every 700 \
   --logging.result_path "$root" >/dev/null 2>"$tmp/f1.err"); rc=$?
[ "$rc" -eq 4 ] && grep -q "no space left writing" "$tmp/f1.err" \
  || fail "disk full: exit $rc, $(cat "$tmp/f1.err")"
dir=$(run_dir "$root")
ls "$dir"/checkpoints/ckpt_*.pbac >/dev/null 2>&1 || fail "disk full: no earlier checkpoint kept"
ls -a "$dir"/checkpoints | grep -q '\.tmp\.' && fail "disk full: a temp file was left"
python3 - "$dir/metrics.jsonl" <<'EOF' || fail "disk full: metrics.jsonl has a broken line"
import json, sys
lines = open(sys.argv[1]).read().split("\n")
for line in lines[:-1]:  # the last piece may be cut mid-line; the complete lines must parse
    json.loads(line)
EOF
"$pbac" train "${common[@]}" "${run[@]}" --logging.checkpoint_every 700 \
  --logging.result_path "$root" --resume auto >"$tmp/f1.log" 2>&1 || fail "resume after disk full: $(tail -1 "$tmp/f1.log")"
for f in metrics.jsonl eval.csv; do
  cmp -s "$ref/$f" "$dir/$f" || fail "resume after disk full: $f differs"
done

# F1 while writing metrics: a 20 KB limit, checkpoints only at the end: metrics.jsonl (the
# largest of the run files) hits it midway.
root="$tmp/full_metrics"
(ulimit -f 20; "$pbac" train "${common[@]}" "${run[@]}" --logging.checkpoint_every 0 \
   --logging.result_path "$root" >/dev/null 2>"$tmp/f1m.err"); rc=$?
[ "$rc" -eq 4 ] && grep -q "no space left writing .*metrics.jsonl: File too large; the last checkpoint is intact" "$tmp/f1m.err" \
  || fail "disk full while writing metrics: exit $rc, $(cat "$tmp/f1m.err")"

# SIGUSR1: a checkpoint now, and the run goes on to the end.
root="$tmp/usr1"
"$pbac" train "${common[@]}" "${run[@]}" --logging.checkpoint_every 0 --logging.result_path "$root" \
  >/dev/null 2>&1 &
pid=$!; wait_for_training "$root" 0; kill -USR1 "$pid"; wait "$pid"; rc=$?
dir=$(run_dir "$root")
[ "$rc" -eq 0 ] && [ "$(ls "$dir"/checkpoints/ckpt_*.pbac | wc -l)" -eq 2 ] \
  || fail "SIGUSR1: exit $rc, checkpoints: $(ls "$dir"/checkpoints)"
for f in metrics.jsonl eval.csv; do cmp -s "$ref/$f" "$dir/$f" || fail "SIGUSR1: $f differs"; done

# F2: not enough free space for the planned checkpoints: refused before anything is allocated.
err=$("$pbac" train --env-id hopper --training.buffer_size 20000000 --logging.keep_checkpoints 1000 \
  --logging.result_path "$tmp/f2" 2>&1 >/dev/null); rc=$?
[ "$rc" -eq 4 ] && grep -q "not enough free space in .* for checkpoints: about" <<<"$err" \
  || fail "space pre-flight: exit $rc, $err"

# K6: a checkpoint written by another MuJoCo build resumes, with one warning (the section is
# rewritten with valid CRCs, as a real other build would have written it).
root="$tmp/other_mujoco"
"$pbac" train "${args[@]}" --logging.result_path "$root" >/dev/null 2>&1 &
pid=$!; wait_for_training "$root" 1; kill -TERM "$pid"; wait "$pid"
dir=$(run_dir "$root")
newest=$(ls "$dir"/checkpoints/ckpt_*.pbac | sort | tail -1)
python3 - "$newest" <<'PY'
import struct, sys, zlib
path = sys.argv[1]
data = open(path, "rb").read()
count = struct.unpack_from("<I", data, 12)[0]
sections = []
for i in range(count):
    entry = data[64 + 64 * i: 128 + 64 * i]
    name = entry[:40].rstrip(b"\0").decode()
    offset, size = struct.unpack_from("<QQ", entry, 40)
    body = data[offset:offset + size]
    sections.append((name, b"MuJoCo 9.9.9" if name == "run.mujoco" else body))
offset = 64 + 64 * count
table = b""
for name, body in sections:
    table += name.encode().ljust(40, b"\0") + struct.pack("<QQII", offset, len(body), zlib.crc32(body), 0)
    offset += len(body)
head = bytearray(64)
head[:8] = b"PBACCKPT"
struct.pack_into("<IIQQI", head, 8, 1, count, offset, 64, zlib.crc32(table))
struct.pack_into("<I", head, 60, zlib.crc32(bytes(head[:60])))
open(path, "wb").write(bytes(head) + table + b"".join(body for _, body in sections))
PY
"$pbac" train "${args[@]}" --logging.result_path "$root" --resume auto >"$tmp/k6.log" 2>&1 \
  || fail "resume of another MuJoCo build's checkpoint: $(tail -1 "$tmp/k6.log")"
[ "$(grep -c "warning: the checkpoint was written by MuJoCo 9.9.9" "$tmp/k6.log")" -eq 1 ] \
  || fail "no single warning about the other MuJoCo build: $(cat "$tmp/k6.log")"
same_as_reference "$root" "resume of a checkpoint from another MuJoCo build"

# A checkpoint computed under another ISA (PBAC_ISA=scalar here; the resume runs the best this
# CPU has) resumes and finishes, with one warning naming both.
if grep -q -w avx2 /proc/cpuinfo; then
  root="$tmp/other_isa"
  PBAC_ISA=scalar "$pbac" train "${args[@]}" --logging.result_path "$root" >/dev/null 2>&1 &
  pid=$!; wait_for_training "$root" 1; kill -TERM "$pid"; wait "$pid"
  "$pbac" train "${args[@]}" --logging.result_path "$root" --resume auto >"$tmp/isa.log" 2>&1 \
    || fail "resume of a checkpoint computed under another ISA: $(tail -1 "$tmp/isa.log")"
  [ "$(grep -c "warning: the checkpoint was computed with scalar, .* this process uses avx" "$tmp/isa.log")" -eq 1 ] \
    || fail "no single warning about the other ISA: $(cat "$tmp/isa.log")"
  [ -f "$(run_dir "$root")/$final" ] || fail "the resumed run under another ISA did not finish"
fi

# A run last written by another pbac build (its config.json names another commit) resumes and
# finishes, with one warning naming both builds.
root="$tmp/other_build"
"$pbac" train "${args[@]}" --logging.result_path "$root" >/dev/null 2>&1 &
pid=$!; wait_for_training "$root" 1; kill -TERM "$pid"; wait "$pid"
python3 - "$(run_dir "$root")/config.json" <<'PY'
import json, sys
path = sys.argv[1]
j = json.load(open(path))
j["provenance"]["git"] = {"commit": "0123456789abcdef", "dirty": False}
json.dump(j, open(path, "w"), indent=2)
PY
"$pbac" train "${args[@]}" --logging.result_path "$root" --resume auto >"$tmp/build.log" 2>&1 \
  || fail "resume of a run written by another build: $(tail -1 "$tmp/build.log")"
[ "$(grep -c "warning: the run was last written by pbac 0123456789abcdef, this is pbac " "$tmp/build.log")" -eq 1 ] \
  || fail "no single warning about the other build: $(cat "$tmp/build.log")"
grep -q "warning: the run was last written" "$tmp/k6.log" && fail "a resume by the same build warned about the build"
same_as_reference "$root" "resume of a run written by another build"

# L1: a diverging run (absurd learning rate) stops with exit 5 at its first update, naming the
# gradient step; the checkpoints taken before stay valid.
root="$tmp/diverge"
err=$("$pbac" train "${common[@]}" "${run[@]}" --logging.checkpoint_every 200 --model.critic_lr 1e30 \
  --logging.result_path "$root" 2>&1 >/dev/null); rc=$?
[ "$rc" -eq 5 ] && grep -q "diverged at gradient step 1: .* = -\?nan" <<<"$err" \
  || fail "divergence: exit $rc, $err"
dir=$(run_dir "$root")
[ "$(ls "$dir"/checkpoints/ckpt_*.pbac 2>/dev/null | wc -l)" -eq 2 ] \
  && [ -f "$dir/checkpoints/ckpt_000000000400.pbac" ] || fail "divergence: checkpoints 200 and 400 not kept"

if [ "$failures" -ne 0 ]; then echo "$failures failure(s)"; exit 1; fi
echo "resume_test: $points kill points, damaged checkpoint, C6, C7, F1 (checkpoint, metrics), F2, K6, another ISA, L1, SIGUSR1: all passed"
