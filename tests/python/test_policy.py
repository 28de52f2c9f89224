"""pbac.load_policy against `pbac eval --observations` (the CLI's evaluation actions), run by
ctest with PBAC_BINARY set to the pbac executable."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import pbac

PBAC = os.environ.get("PBAC_BINARY", "")
pytestmark = pytest.mark.skipif(not PBAC, reason="PBAC_BINARY is not set")


def train(tmp_path, algorithm, env):
    subprocess.run([PBAC, "train", "--model.name", algorithm, "--env-id", env, "--total-timesteps", "600",
                    "--training.warmup_steps", "300", "--training.eval_frequency", "600",
                    "--training.eval_episodes", "3", "--model.actor_hidden_dim", "16",
                    "--model.critic_hidden_dim", "16", "--training.batch_size", "32",
                    "--logging.checkpoint_every", "300", "--logging.result_path", str(tmp_path / "runs"),
                    "--no-logging.progress"], check=True, capture_output=True)
    (run,) = (tmp_path / "runs" / env / algorithm / "seed_001").iterdir()
    return run


def cli_actions(run, obs, tmp_path, *extra):
    csv = tmp_path / "obs.csv"
    np.savetxt(csv, obs, delimiter=",", fmt="%.9g")
    out = subprocess.run([PBAC, "eval", "--run", str(run), "--observations", str(csv), *extra],
                         check=True, capture_output=True, text=True).stdout
    return np.array([[np.float32(v) for v in line.split(",")] for line in out.splitlines()], np.float32)


@pytest.mark.parametrize("algorithm,env", [("pbac", "reacher-easy"), ("td3", "pendulum"),
                                           ("sunrise", "pendulum")])
def test_policy_reproduces_pbac_eval(tmp_path, algorithm, env):
    run = train(tmp_path, algorithm, env)
    policy = pbac.load_policy(run, threads=2)
    assert (policy.env, policy.algorithm) == (env, algorithm)
    assert policy.model.endswith("final_model.safetensors")
    obs = np.random.default_rng(1).normal(0, 2, (7, policy.obs_dim)).astype(np.float32)
    got = policy(obs)
    assert got.shape == (7, policy.act_dim) and got.dtype == np.float32
    assert got.tobytes() == cli_actions(run, obs, tmp_path).tobytes()
    # One observation, one action row: the same up to float rounding (a 1-row batch takes other
    # kernel tiles than a 7-row one, so the sums may round differently in the last bit).
    single = policy(obs[3])
    assert single.shape == (policy.act_dim,)
    np.testing.assert_allclose(single, got[3], rtol=1e-5, atol=1e-6)
    # The same weights named by file, and a checkpoint of the run.
    assert pbac.load_policy(run / "final_model.safetensors")(obs).tobytes() == got.tobytes()
    ckpt = sorted((run / "checkpoints").glob("ckpt_*.pbac"))[-1]
    from_ckpt = pbac.load_policy(ckpt)
    assert from_ckpt.model == str(ckpt)
    assert from_ckpt(obs).tobytes() == cli_actions(run, obs, tmp_path, "--checkpoint", str(ckpt)).tobytes()


def test_policy_errors(tmp_path):
    with pytest.raises(pbac.InputDataError, match="cannot read the run's config"):
        pbac.load_policy(tmp_path / "no-run")
    run = train(tmp_path, "sac", "pendulum")
    policy = pbac.load_policy(run)
    with pytest.raises(pbac.UsageError, match=r"expected \[batch, 3\] or \[3\]"):
        policy(np.zeros((2, 4), np.float32))
    with pytest.raises(pbac.UsageError, match="latest or the path"):
        pbac.load_policy(run, checkpoint=str(tmp_path / "nope.pbac"))


def test_train_returns_the_run_folder_and_maps_errors(tmp_path):
    run = pbac.train({"env.name": "pendulum", "training.max_steps": 300}, training__warmup_steps=100,
                     training__eval_frequency=300, training__eval_episodes=1,
                     model__actor_hidden_dim=8, model__critic_hidden_dim=8, training__batch_size=16,
                     logging__result_path=str(tmp_path / "runs"), seed=4)
    assert run.parent == tmp_path / "runs" / "pendulum" / "pbac" / "seed_004"
    assert (run / "final_model.safetensors").is_file()
    with pytest.raises(pbac.UsageError, match="did you mean --training.gamma"):
        pbac.train(training__gama=0.9, logging__result_path=str(tmp_path / "runs"))
    with pytest.raises(pbac.UsageError, match="only section keys are switches"):
        pbac.train(seed=True)
