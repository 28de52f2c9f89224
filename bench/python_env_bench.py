"""Python-side env steps/s of pbac.make_vec against pbac-bench env on the same task, envs and
threads, measured side by side in one run (the overhead of the binding per step() call).

    PYTHONPATH=build/python /usr/bin/python3 bench/python_env_bench.py build/apps/pbac-bench/pbac-bench \
        --env hopper --num-envs 16 --threads 2

Prints one JSON object: python and cpp steps/s (median of the repetitions) and their ratio.
Actions are uniform in [-1, 1], drawn before the timed loop (as pbac-bench does), so what is
timed is step() itself: the binding, the engine and the new output arrays.
"""

import argparse
import json
import statistics
import subprocess
import time

import numpy as np

import pbac


def python_steps_per_s(env, num_envs, threads, seconds, repetitions):
    envs = pbac.make_vec(env, num_envs=num_envs, threads=threads, seed=1)
    envs.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (64, num_envs, envs.act_dim)).astype(np.float32)
    rates = []
    for _ in range(repetitions):
        steps, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            for a in actions:
                envs.step(a)
            steps += len(actions) * num_envs
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("pbac_bench")
    p.add_argument("--env", default="hopper")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seconds", type=float, default=1.0)
    p.add_argument("--repetitions", type=int, default=5)
    a = p.parse_args()
    cpp = json.loads(subprocess.run(
        [a.pbac_bench, "env", "--env", a.env, "--num-envs", str(a.num_envs), "--threads",
         str(a.threads), "--repetitions", str(a.repetitions), "--min-time", str(a.seconds), "--json"],
        check=True, capture_output=True, text=True).stdout)["env_steps_per_s"]["median"]
    py = python_steps_per_s(a.env, a.num_envs, a.threads, a.seconds, a.repetitions)
    print(json.dumps({"env": a.env, "num_envs": a.num_envs, "threads": a.threads,
                      "python_steps_per_s": round(py), "cpp_steps_per_s": round(cpp),
                      "ratio": round(py / cpp, 3)}))


if __name__ == "__main__":
    main()
