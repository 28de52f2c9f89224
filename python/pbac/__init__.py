"""pbac: the C++ engine of pbac (vectorized MuJoCo tasks) from Python.

    import numpy as np, pbac
    envs = pbac.make_vec("hopper", num_envs=16, threads=2, seed=1)
    obs, info = envs.reset()
    for _ in range(1000):
        actions = np.random.uniform(-1, 1, (envs.num_envs, envs.act_dim)).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(actions)

Conventions (Gymnasium's vector envs, with these differences):
- Autoreset is same-step (Gymnasium 0.29's, not 1.0's next-step): when env i's episode ends in
  step(), obs[i] is already the first observation of its next episode; the observation it ended
  on is info["final_obs"][i] and info["_final_obs"][i] is True. Store final_obs as the
  transition's next observation. terminated (the MDP ended) and truncated (the time limit, or a
  physics fault: info["physics_reset"]) are kept apart.
- Actions are agent actions in [-1, 1], float32 [num_envs, act_dim] (action_space); the env
  multiplies them by spec["action_scale"]. Out-of-range finite values are clipped (counted in
  counters()); a NaN or infinity raises NumericalError (a ValueError) naming the env and
  dimension, a wrong shape UsageError (a ValueError), before any env is stepped.
- info["episode"]["r"] / ["l"] are the return and length of the episodes that ended in this step
  (rows where info["_episode"] is True), as RecordEpisodeStatistics gives them.
- Every array returned is new: a later step never overwrites it.
- The same seed gives the same numbers whatever the thread count.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import _pbac

__all__ = ["make_vec", "envs", "load_policy", "train", "Policy", "VecEnv", "Box", "Error", "UsageError", "InputDataError",
           "IoError", "NumericalError", "InternalError"]


class Error(Exception):
    """An error of the C++ engine; its message is the one-line message pbac's CLI prints."""


class UsageError(Error, ValueError):
    """A bad argument, key, type or range (the CLI's exit code 2)."""


class InputDataError(Error):
    """A model or checkpoint file that cannot be used (exit code 3)."""


class IoError(Error, OSError):
    """An I/O failure, a full disk (exit code 4)."""


class NumericalError(Error, ValueError):
    """Non-finite values (exit code 5), e.g. a NaN action."""


class InternalError(Error, RuntimeError):
    """A broken invariant or a MuJoCo fatal error (exit code 70): a bug to report."""


# The CLI's exit code of each error class (core::ErrorKind): the engine raises these, and
# train() maps the exit code of `pbac train` back through the same table.
_EXCEPTION_OF_EXIT_CODE = {2: UsageError, 3: InputDataError, 4: IoError, 5: NumericalError,
                           70: InternalError}
_pbac._set_exceptions(_EXCEPTION_OF_EXIT_CODE)


@dataclass(frozen=True)
class Box:
    """A box space (Gymnasium's Box fields, without depending on Gymnasium)."""

    low: np.ndarray
    high: np.ndarray
    shape: tuple
    dtype: type = np.float32


def envs() -> list[dict]:
    """Every task: id, obs_dim, act_dim, action_scale, frame_skip, dt, max_episode_steps,
    reward_variant (the same table as `pbac envs --json`)."""
    return _pbac.envs()


class VecEnv:
    """num_envs copies of one task stepped in parallel by the C++ VecEnv (see the module
    docstring for the conventions). Use make_vec() to create one."""

    def __init__(self, env_id: str, num_envs: int, threads: int, seed: int, **env_options):
        unknown = set(env_options) - {"delay", "ctrl_cost_weight", "model_file",
                                      "goal_observable", "dense_reward"}
        if unknown:
            raise UsageError(f"make_vec: unknown env option(s) {sorted(unknown)}; expected "
                             "delay, ctrl_cost_weight, model_file, goal_observable or "
                             "dense_reward")
        self._env = _pbac.VecEnv(env_id, int(num_envs), int(threads), int(seed), **env_options)
        self.spec = self._env.spec
        self.num_envs = self._env.num_envs
        self.obs_dim = self.spec["obs_dim"]
        self.act_dim = self.spec["act_dim"]
        inf = np.full(self.obs_dim, np.inf, dtype=np.float32)
        self.single_observation_space = Box(-inf, inf, (self.obs_dim,))
        self.single_action_space = Box(np.full(self.act_dim, -1, np.float32),
                                       np.full(self.act_dim, 1, np.float32), (self.act_dim,))
        self.observation_space = Box(np.tile(-inf, (self.num_envs, 1)),
                                     np.tile(inf, (self.num_envs, 1)),
                                     (self.num_envs, self.obs_dim))
        self.action_space = Box(np.full((self.num_envs, self.act_dim), -1, np.float32),
                                np.full((self.num_envs, self.act_dim), 1, np.float32),
                                (self.num_envs, self.act_dim))

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Starts a new episode in every env: (obs [num_envs, obs_dim] float32, info {}).
        With a seed, the envs' reset streams start again from it (the same seed, the same
        episodes); without, they go on."""
        if options:
            raise UsageError("reset: options are not supported; expected None")
        return self._env.reset(None if seed is None else int(seed))

    def step(self, actions):
        """One step of every env: (obs, reward, terminated, truncated, info)."""
        return self._env.step(np.asarray(actions))

    def counters(self) -> dict:
        """Totals since construction: steps, episodes, physics_resets, clipped_action_values."""
        return self._env.counters()

    def close(self):
        pass


def make_vec(env_id: str, num_envs: int = 1, threads: int = 1, seed: int = 0,
             **env_options) -> VecEnv:
    """A VecEnv of `num_envs` envs of task `env_id` (see envs()) on `threads` threads (counting
    the caller's), reset streams from `seed`. env_options: delay, ctrl_cost_weight (locomotion
    tasks), model_file (an MJCF file in place of the built-in model), goal_observable and
    dense_reward (Meta-World tasks: the goal in the observation, Meta-World's shaped reward)."""
    return VecEnv(env_id, num_envs, threads, seed, **env_options)


class Policy:
    """A trained run's evaluation policy over the C++ agent: policy(obs) gives what `pbac eval`
    plays for those observations (its actor, its eval_action: e.g. PBAC's mean over heads), in
    the agent's units [-1, 1]. obs: [batch, obs_dim] or [obs_dim] (float32 or convertible).
    The GIL is released while the actor runs. Use load_policy() to create one."""

    def __init__(self, path, checkpoint="", threads=1, allow_changed_model=False):
        self._policy = _pbac.Policy(str(path), str(checkpoint), int(threads), bool(allow_changed_model))
        self.obs_dim = self._policy.obs_dim
        self.act_dim = self._policy.act_dim
        self.env = self._policy.env
        self.algorithm = self._policy.algorithm
        self.model = self._policy.model  # the file the weights came from
        self.skipped_checkpoints = self._policy.skipped_checkpoints

    def __call__(self, obs):
        return self._policy(np.asarray(obs))


def load_policy(path, checkpoint: str = "", threads: int = 1,
                allow_changed_model: bool = False) -> Policy:
    """The policy of a run folder (its final model, else its newest valid checkpoint), of its
    final_model.safetensors, or of one of its checkpoint files; checkpoint="latest" or a path
    picks a checkpoint as `pbac eval --checkpoint` does. A run trained on a model file that has
    changed since is refused (InputDataError) unless allow_changed_model."""
    return Policy(path, checkpoint, threads, allow_changed_model)



def _pbac_binary() -> str:
    """The pbac executable: $PBAC_BINARY, else the copy installed with this package, else the
    build tree's (this package is <build>/python/pbac there)."""
    here = pathlib.Path(__file__).resolve().parent
    for candidate in (os.environ.get("PBAC_BINARY"), here / "bin" / "pbac",
                      here.parents[1] / "apps" / "pbac" / "pbac"):
        if candidate and pathlib.Path(candidate).is_file():
            return str(candidate)
    raise InternalError(f"pbac.train: no pbac executable beside {here} (set PBAC_BINARY)")


def _flag(name: str, value) -> list:
    # training__max_steps -> --training.max_steps; env_id -> --env-id (the CLI's aliases)
    key = name.replace("__", ".") if "__" in name or "." in name else name.replace("_", "-")
    if isinstance(value, bool):
        if "." not in key:
            raise UsageError(f"pbac.train: {name} = {value}: only section keys are switches")
        section, _, leaf = key.rpartition(".")
        return [f"--{key}"] if value else [f"--no-{section}.{leaf}"]
    if isinstance(value, (list, tuple)):
        raise UsageError(f"pbac.train: {name} = {value!r}: expected one value (use pbac sweep for grids)")
    return [f"--{key}", str(value)]


def train(config: Optional[dict] = None, *, resume: str = "never", **keys) -> pathlib.Path:
    """Trains with the C++ trainer, exactly as `pbac train` (it is run as a child process: the
    same keys, run folder, checkpoints, resume and exit codes), and returns the run folder.

        pbac.train({"env.name": "pendulum", "training.max_steps": 20000})
        pbac.train(env_id="hopper", training__max_steps=20000, model__num_critics=5)

    Keys: a dict of "section.key" -> value, and/or keyword arguments with "__" for the dot
    (or the CLI aliases env_id, total_timesteps, num_envs, seed). Booleans are switches.
    A failure raises the exception of the CLI's exit code with its last error line."""
    args = [_pbac_binary(), "train", "--resume", resume, "--no-logging.progress"]
    for name, value in {**(config or {}), **keys}.items():
        args += _flag(name, value)
    result = subprocess.run(args, capture_output=True, text=True)
    if result.returncode != 0:
        lines = [l for l in result.stderr.splitlines() if l.startswith("pbac")] or result.stderr.splitlines() or [""]
        message = lines[-1].removeprefix("pbac: ")
        raise _EXCEPTION_OF_EXIT_CODE.get(result.returncode, Error)(
            message or f"pbac train exited with {result.returncode}")
    for line in reversed(result.stdout.splitlines() + result.stderr.splitlines()):
        if line.startswith("run folder: "):
            return pathlib.Path(line.removeprefix("run folder: "))
    raise InternalError("pbac.train: pbac train finished without naming its run folder")
