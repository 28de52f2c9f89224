#!/usr/bin/env bash
# pip install of the package (pyproject.toml + setup.py) into a fresh virtual environment,
# offline (--no-build-isolation --no-index: Debian's setuptools, wheel and numpy), reusing the
# configured build folder; then the installed package is imported from elsewhere and used
# (make_vec, and train + load_policy through the pbac executable installed with it).
# Usage: pip_install_test.sh SOURCE_DIR BUILD_DIR PYTHON
set -u
src="$1"; build="$2"; python="$3"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$python" -m venv --system-site-packages "$tmp/venv" || { echo "FAIL: python3 -m venv"; exit 1; }
PBAC_CMAKE_BUILD_DIR="$build" "$tmp/venv/bin/pip" install -q --no-build-isolation --no-deps \
  --no-index "$src" >"$tmp/pip.log" 2>&1 || { echo "FAIL: pip install:"; cat "$tmp/pip.log"; exit 1; }
cd "$tmp" && "$tmp/venv/bin/python" - "$tmp/venv" "$src/vecenv/tasks/tasks.inc" <<'PY' || exit 1
import sys, numpy as np, pbac
assert pbac.__file__.startswith(sys.argv[1]), pbac.__file__  # the installed copy, not the tree
registered = sum(line.startswith("PBAC_TASK(") for line in open(sys.argv[2]))  # the registry
assert len(pbac.envs()) == registered, (len(pbac.envs()), registered)
envs = pbac.make_vec("reacher-easy", num_envs=4, threads=2, seed=3)
obs, _ = envs.reset()
obs, reward, terminated, truncated, info = envs.step(np.zeros((4, 2), np.float32))
assert obs.shape == (4, 6) and reward.shape == (4,)
run = pbac.train({"env.name": "pendulum", "training.max_steps": 300, "training.warmup_steps": 100,
                  "training.eval_frequency": 300, "training.eval_episodes": 1,
                  "model.actor_hidden_dim": 8, "model.critic_hidden_dim": 8,
                  "training.batch_size": 16, "logging.result_path": sys.argv[1] + "/runs"})
assert pbac.train.__module__ == "pbac" and (run / "final_model.safetensors").is_file(), run
assert pbac.load_policy(run)(np.zeros(3, np.float32)).shape == (1,)
print("pip_install_test: ok,", pbac.__file__)
PY
