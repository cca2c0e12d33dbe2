"""``skyloop.VectorEnv``: a batch of skyloop vehicles as a ``gymnasium.vector.VectorEnv``.

The batch lives in Rust (``skyloop._skyloop.Batch``): one step of every env runs there with the
GIL released, on its own threads, and writes observations, rewards and endings into arrays
allocated once here. docs/training.md gives the spaces, the reward and the rates.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ._skyloop import Batch

_MODES = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.DISABLED: "disabled"}


class VectorEnv(gym.vector.VectorEnv):
    """``num_envs`` vehicles of one configuration.

    config: a TOML file as every skyloop run takes (its ``[train]`` section says what an action
    and an observation are); None for the defaults. overrides: ``key=value`` strings, as
    ``--set`` takes them (``["train.action=attitude"]``). threads: worker threads (default: every
    CPU). autoreset_mode: ``NEXT_STEP`` (Gymnasium's default) or ``DISABLED`` (then
    ``reset(options={"reset_mask": mask})``). copy: return copies of the outputs (True) or the
    arrays the batch writes into, valid until the next call (False).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        config: str | os.PathLike | None = None,
        overrides: list[str] | tuple[str, ...] = (),
        threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
    ):
        mode = AutoresetMode(autoreset_mode)
        if mode not in _MODES:
            raise ValueError(f"autoreset_mode {mode}: one of {list(_MODES)}")
        self._batch = Batch(
            num_envs,
            None if config is None else os.fspath(config),
            list(overrides),
            threads or os.cpu_count() or 1,
            _MODES[mode],
        )
        self.num_envs = num_envs
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.single_observation_space = gym.spaces.Box(
            -np.inf, np.inf, (self._batch.obs_dim,), np.float32
        )
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._copy = copy
        self._obs = np.zeros((num_envs, self._batch.obs_dim), np.float32)
        self._reward = np.zeros(num_envs, np.float64)
        self._terminated = np.zeros(num_envs, np.bool_)
        self._truncated = np.zeros(num_envs, np.bool_)

    @property
    def batch(self) -> Batch:
        """The Rust batch: its timing, state hashes and configuration."""
        return self._batch

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed if seed is None or isinstance(seed, (int, np.integer)) else int(seed[0]))
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.ascontiguousarray(mask, dtype=np.bool_)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"reset_mask: shape {mask.shape}, not ({self.num_envs},)")
        if seed is None or isinstance(seed, (int, np.integer)):
            self._batch.reset(self._obs, None if seed is None else int(seed), mask)
        else:
            # One seed an env, as Gymnasium's vector envs take a list.
            seeds = np.ascontiguousarray(seed, dtype=np.uint64)
            if seeds.shape != (self.num_envs,):
                raise ValueError(f"seed: one int, or {self.num_envs} of them (got {seeds.shape})")
            self._batch.reset(self._obs, None, mask, seeds)
        return self._out(self._obs), {}

    def step(self, actions):
        actions = np.ascontiguousarray(actions, dtype=np.float32)
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions: shape {actions.shape}, not {self.action_space.shape}")
        self._batch.step(actions, self._obs, self._reward, self._terminated, self._truncated)
        return (
            self._out(self._obs),
            self._out(self._reward),
            self._out(self._terminated),
            self._out(self._truncated),
            {},
        )

    def _out(self, a: np.ndarray) -> np.ndarray:
        return a.copy() if self._copy else a
