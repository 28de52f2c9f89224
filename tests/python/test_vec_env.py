"""The Python package pbac against the C++ engine (run by ctest: python_test).

Needs PYTHONPATH=<build>/python and PBAC_VEC_ENV_REFERENCE=<build>/tests/python/vec_env_reference.
"""

import os
import subprocess
import time

import numpy as np
import pytest

import pbac

REFERENCE = os.environ.get("PBAC_VEC_ENV_REFERENCE", "")


def random_actions(steps, num_envs, act_dim, seed):
    rng = np.random.default_rng(seed)
    # Some values beyond [-1, 1]: clipping is part of what must match.
    return rng.uniform(-1.2, 1.2, (steps, num_envs, act_dim)).astype(np.float32)


def python_rollout(env_id, num_envs, seed, threads, actions):
    envs = pbac.make_vec(env_id, num_envs=num_envs, threads=threads, seed=seed)
    obs, info = envs.reset()
    assert info == {}
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = envs.step(a)
        out += [obs, info["final_obs"], reward, terminated.astype(np.uint8), truncated.astype(np.uint8)]
    return out


def reference_rollout(tmp_path, env_id, num_envs, seed, threads, actions):
    act_file, out_file = tmp_path / "actions.f32", tmp_path / "out.bin"
    actions.tofile(act_file)
    subprocess.run([REFERENCE, env_id, str(num_envs), str(seed), str(threads), str(len(actions)),
                    str(act_file), str(out_file)], check=True)
    raw = out_file.read_bytes()
    spec = next(e for e in pbac.envs() if e["id"] == env_id)
    n, d = num_envs, spec["obs_dim"]
    pos = 0

    def take(dtype, count, shape):
        nonlocal pos
        size = np.dtype(dtype).itemsize * count
        a = np.frombuffer(raw[pos:pos + size], dtype=dtype).reshape(shape)
        pos += size
        return a

    out = [take(np.float32, n * d, (n, d))]
    for _ in actions:
        out += [take(np.float32, n * d, (n, d)), take(np.float32, n * d, (n, d)),
                take(np.float32, n, (n,)), take(np.uint8, n, (n,)), take(np.uint8, n, (n,))]
    assert pos == len(raw)
    return out


@pytest.mark.skipif(not REFERENCE, reason="PBAC_VEC_ENV_REFERENCE is not set")
@pytest.mark.parametrize("env_id,steps", [("hopper", 300), ("cartpole-swingup", 1100),
                                          ("reacher-easy", 120), ("pendulum", 250)])
def test_bit_identical_to_the_engine(tmp_path, env_id, steps):
    num_envs = 5
    spec = next(e for e in pbac.envs() if e["id"] == env_id)
    actions = random_actions(steps, num_envs, spec["act_dim"], seed=3)
    got = python_rollout(env_id, num_envs, 11, 2, actions)
    want = reference_rollout(tmp_path, env_id, num_envs, 11, 1, actions)
    assert len(got) == len(want)
    for i, (g, w) in enumerate(zip(got, want)):
        assert g.shape == w.shape and g.tobytes() == w.tobytes(), f"{env_id}: array {i} differs"


def test_same_seed_same_numbers_whatever_the_threads():
    actions = random_actions(200, 8, 3, seed=5)
    one = python_rollout("hopper", 8, 7, 1, actions)
    two = python_rollout("hopper", 8, 7, 2, actions)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(one, two))
    other_seed = python_rollout("hopper", 8, 8, 1, actions)
    assert one[0].tobytes() != other_seed[0].tobytes()


def test_reset_with_a_seed_repeats_the_episodes():
    envs = pbac.make_vec("hopper", num_envs=3, seed=1)
    first, _ = envs.reset(seed=42)
    envs.step(np.zeros((3, 3), np.float32))
    again, _ = envs.reset(seed=42)
    assert first.tobytes() == again.tobytes()
    fresh, _ = pbac.make_vec("hopper", num_envs=3, seed=42).reset()
    assert fresh.tobytes() == first.tobytes()


def test_same_step_autoreset_and_final_observation():
    # cartpole-swingup ends by its 1000-step time limit only: every env truncates at step 1000.
    envs = pbac.make_vec("cartpole-swingup", num_envs=2, seed=1)
    obs, _ = envs.reset()
    total = np.zeros(2)
    for t in range(1, 1001):
        prev = obs
        obs, reward, terminated, truncated, info = envs.step(np.full((2, 1), 0.3, np.float32))
        total += reward
        assert not terminated.any()
        if t < 1000:
            assert not truncated.any() and not info["_final_obs"].any() and not info["_episode"].any()
            assert np.array_equal(info["final_obs"], obs)
        else:
            assert truncated.all() and info["_final_obs"].all() and info["_episode"].all()
            # obs is the next episode's first observation, final_obs the last one of this episode
            assert not np.array_equal(info["final_obs"], obs)
            assert np.allclose(info["episode"]["r"], total, rtol=1e-4)
            assert (info["episode"]["l"] == 1000).all()
    assert envs.counters()["episodes"] == 2
    assert prev.shape == (2, 5)


def test_spaces_and_envs_table():
    table = {e["id"]: e for e in pbac.envs()}
    tasks_inc = os.path.join(os.path.dirname(__file__), "..", "..", "vecenv", "tasks", "tasks.inc")
    with open(tasks_inc) as f:  # the registry itself, one PBAC_TASK line per task
        assert len(table) == sum(line.startswith("PBAC_TASK(") for line in f)
    assert (table["metaworld-reach"]["obs_dim"], table["metaworld-reach"]["act_dim"]) == (39, 4)
    assert (table["humanoid"]["obs_dim"], table["humanoid"]["act_dim"]) == (348, 17)
    envs = pbac.make_vec("walker2d", num_envs=4, threads=2)
    assert envs.single_observation_space.shape == (17,)
    assert envs.action_space.shape == (4, 6)
    assert (envs.single_action_space.low == -1).all() and (envs.single_action_space.high == 1).all()
    assert envs.spec["max_episode_steps"] == 1000


def test_metaworld_settings_goal_observable_and_dense_reward():
    hidden = pbac.make_vec("metaworld-reach", num_envs=2, seed=3)
    shown = pbac.make_vec("metaworld-reach", num_envs=2, seed=3, goal_observable=True)
    dense = pbac.make_vec("metaworld-reach", num_envs=2, seed=3, dense_reward=True)
    obs_h, _ = hidden.reset()
    obs_s, _ = shown.reset()
    dense.reset()
    assert (obs_h[:, 36:] == 0).all()
    # The goal, in reach's goal space [(-0.1, 0.8, 0.05), (0.1, 0.9, 0.3)], the rest unchanged.
    assert ((obs_s[:, 36:] >= [-0.1, 0.8, 0.05]) & (obs_s[:, 36:] <= [0.1, 0.9, 0.3])).all()
    assert np.array_equal(obs_h[:, :36], obs_s[:, :36])
    a = np.random.default_rng(0).uniform(-1, 1, (2, 4)).astype(np.float32)
    _, r_sparse, *_ = hidden.step(a)
    _, r_dense, *_ = dense.step(a)
    assert set(np.unique(r_sparse)) <= {-1.0, 0.0}
    assert ((r_dense > 0) & (r_dense <= 10)).all()
    with pytest.raises(pbac.UsageError, match="not a Meta-World task"):
        pbac.make_vec("hopper", dense_reward=True)


def test_errors_map_to_exceptions_with_the_engines_messages():
    with pytest.raises(pbac.UsageError, match=r"unknown env 'hoper'.*hopper"):
        pbac.make_vec("hoper")
    with pytest.raises(ValueError):  # UsageError is a ValueError
        pbac.make_vec("hopper", num_envs=0)
    with pytest.raises(pbac.UsageError, match="unknown env option"):
        pbac.make_vec("hopper", dealy=1.0)
    envs = pbac.make_vec("hopper", num_envs=2)
    with pytest.raises(pbac.UsageError, match="before reset"):
        envs.step(np.zeros((2, 3), np.float32))
    envs.reset()
    with pytest.raises(pbac.UsageError, match=r"hopper: actions of shape \(2, 2\); expected \(2, 3\)"):
        envs.step(np.zeros((2, 2), np.float32))
    bad = np.zeros((2, 3), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(pbac.NumericalError, match=r"^hopper: env 1: action\[2\] = nan") as e:
        envs.step(bad)
    assert isinstance(e.value, ValueError)
    with pytest.raises(pbac.InputDataError):
        pbac.make_vec("hopper", model_file="/nonexistent/model.xml")


def test_random_policy_loop_and_steps_per_second():
    # A CleanRL-style loop: 16 envs, random actions, episodes counted from info.
    envs = pbac.make_vec("hopper", num_envs=16, threads=2, seed=1)
    obs, _ = envs.reset(seed=1)
    rng = np.random.default_rng(0)
    episodes, steps = 0, 2000
    start = time.perf_counter()
    for _ in range(steps // 16):
        actions = rng.uniform(-1, 1, (16, 3)).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(actions)
        episodes += int(info["_episode"].sum())
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
    elapsed = time.perf_counter() - start
    assert episodes > 0  # random hopper falls within a few dozen steps
    assert envs.counters()["steps"] == (steps // 16) * 16  # summed over the envs
    print(f"python loop: {steps / elapsed:.0f} env steps/s (hopper, 16 envs, 2 threads)")
