#!/usr/bin/env bash
# pbac render end to end: an MP4 whose stream ffprobe reads back (codec, size, frame count),
# PNG frames that are not one colour, the same returns as pbac eval, both GL backends, and the
# refusals (pendulum, no GL stack, bad sizes, an unknown camera); pbac train
# --logging.video_every: the videos, and a run identical to one without them.
# Usage: render_test.sh PATH_TO_PBAC
set -u
pbac="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
py=/usr/bin/python3

train() {  # train ENV
  "$pbac" train --env-id "$1" --total-timesteps 600 --training.warmup_steps 300 --training.eval_frequency 600 \
    --training.eval_episodes 2 --model.actor_hidden_dim 16 --model.critic_hidden_dim 16 \
    --training.batch_size 32 --logging.result_path "$tmp/runs" --no-logging.progress >/dev/null 2>&1 \
    || fail "train $1"
  ls -d "$tmp"/runs/"$1"/pbac/seed_001/* | head -1
}
hopper=$(train hopper)
cartpole=$(train cartpole-swingup)
pendulum=$(train pendulum)

# MP4: two hopper episodes side by side (tiles 160 x 120), frames = the reset + the longest episode.
"$pbac" render --run "$hopper" --episodes 2 --out "$tmp/h.mp4" --width 160 --height 120 --seed 5 \
  >"$tmp/render.json" 2>"$tmp/render.err" || fail "render mp4: $(cat "$tmp/render.err")"
"$pbac" eval --run "$hopper" --episodes 2 --seed 5 >"$tmp/eval.json" 2>/dev/null || fail "eval"
probe=$(ffprobe -v error -select_streams v:0 -show_entries stream=codec_name,width,height -of csv=p=0 "$tmp/h.mp4")
frames=$(ffprobe -v error -select_streams v:0 -show_entries frame=pts -of csv=p=0 "$tmp/h.mp4" | wc -l)
$py - "$tmp/render.json" "$tmp/eval.json" "$probe" "$frames" <<'PY' || fail "render mp4 against eval and ffprobe"
import json, sys
r, e = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
assert r["returns"] == e["returns"] and r["lengths"] == e["lengths"], (r["returns"], e["returns"])
assert sys.argv[3] == "h264,320,120", sys.argv[3]
assert r["frames"] == 1 + max(r["lengths"]) == int(sys.argv[4]), (r["frames"], r["lengths"], sys.argv[4])
PY

# PNG frames (OSMesa this time): one cartpole episode at 64 x 48, every frame a file, not one colour.
PBAC_GL=osmesa "$pbac" render --run "$cartpole" --out "$tmp/frames/" --width 64 --height 48 \
  >"$tmp/png.json" 2>"$tmp/png.err" || fail "render png: $(cat "$tmp/png.err")"
grep -q '"gl": "osmesa"' "$tmp/png.json" || fail "PBAC_GL=osmesa was not used"
$py - "$tmp/png.json" "$tmp/frames" <<'PY' || fail "PNG frames"
import json, os, sys
import matplotlib.image as mpimg
r = json.load(open(sys.argv[1]))
files = sorted(os.listdir(sys.argv[2]))
assert len(files) == r["frames"] == 1 + r["lengths"][0], (len(files), r["frames"], r["lengths"])
for name in (files[0], files[len(files) // 2]):
    img = mpimg.imread(os.path.join(sys.argv[2], name))
    assert img.shape[:2] == (48, 64), img.shape
    assert len({tuple(p) for p in img.reshape(-1, img.shape[2])}) > 5, name + " is (nearly) one colour"
PY

# logging.video_every: videos of the first evaluation episode at steps 0, 500, 1000, and the same
# run (eval.csv, metrics.jsonl) as without them.
for videos in 0 500; do
  "$pbac" train --env-id cartpole-swingup --total-timesteps 1000 --training.warmup_steps 300 \
    --training.eval_frequency 500 --training.eval_episodes 2 --model.actor_hidden_dim 16 \
    --model.critic_hidden_dim 16 --training.batch_size 32 --logging.result_path "$tmp/video$videos" \
    --no-logging.progress --logging.video_every $videos >/dev/null 2>"$tmp/video$videos.err" \
    || fail "train --logging.video_every $videos: $(tail -1 "$tmp/video$videos.err")"
done
with=$(ls -d "$tmp"/video500/cartpole-swingup/pbac/seed_001/*); without=$(ls -d "$tmp"/video0/cartpole-swingup/pbac/seed_001/*)
[ "$(ls "$with/videos" | tr '\n' ' ')" = "step_000000000.mp4 step_000000500.mp4 step_000001000.mp4 " ] \
  || fail "videos: $(ls "$with/videos" 2>&1 | tr '\n' ' ')"
[ ! -e "$without/videos" ] || fail "a run without logging.video_every has videos"
for f in "$with"/videos/*.mp4; do
  [ "$(ffprobe -v error -select_streams v:0 -show_entries frame=pts -of csv=p=0 "$f" | wc -l)" = 1000 ] \
    || fail "$f: not the 1000 frames of a cartpole episode"
done
cmp -s "$with/eval.csv" "$without/eval.csv" && cmp -s "$with/metrics.jsonl" "$without/metrics.jsonl" \
  || fail "rendering videos changed the run"

# Refusals: one line each, the documented exit codes.
expect() {  # expect CODE TEXT ARGS...
  local want=$1 text=$2; shift 2
  local err rc
  err=$("$@" 2>&1 >/dev/null); rc=$?
  [ "$rc" -eq "$want" ] && grep -qF -- "$text" <<<"$err" && [ "$(grep -c . <<<"$err")" -eq 1 ] \
    || fail "$*: exit $rc (want $want): $err"
}
expect 2 "pendulum has no MuJoCo model" "$pbac" render --run "$pendulum"
expect 2 "logging.video_every = 100: pendulum has no MuJoCo model to render" "$pbac" train --env-id pendulum \
  --logging.video_every 100 --logging.result_path "$tmp/no"
expect 2 "--width = 15: expected an even integer in [16, 4096]" "$pbac" render --run "$hopper" --width 15
expect 2 "--camera nope: the model has no such camera" "$pbac" render --run "$hopper" --camera nope --out "$tmp/c.mp4"
expect 2 "--episodes = 65" "$pbac" render --run "$hopper" --episodes 65
expect 4 "install Mesa's libegl-mesa0" env PBAC_GL=egl __EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent.json \
  "$pbac" render --run "$hopper" --out "$tmp/none.mp4"

if [ $failures -eq 0 ]; then echo "render_test: all passed"; else echo "render_test: $failures failed"; fi
exit $((failures > 0))
