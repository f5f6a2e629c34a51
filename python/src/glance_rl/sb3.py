"""Stable-Baselines3 at native speed: the native vector environment as an SB3
``VecEnv`` (``pip install "glance-rl[sb3]"``).

SB3 takes only its own ``VecEnv``; over single environments
(``DummyVecEnv``) every step is N Python calls. :class:`DriveVecEnv` steps
all N in one Rust call and converts what differs:

- **autoreset**: the native environment resets an environment at the step
  *after* its episode's last one (Gymnasium's next-step autoreset); SB3 wants
  the reset in the *same* step, with the last observation in
  ``info["terminal_observation"]``. The adapter resets the environments whose
  episode just ended at once (one Rust call for all of them, their random
  streams going on, as a single environment's unseeded ``reset()`` does);
- **infos**: one dict per environment, with the keys a single
  ``glance/Drive-v0`` gives (``state``, ``state_index``, ``off_road``,
  ``red_light``, ``signal_entry``, and ``collision`` on a world with road
  users) and SB3's ``TimeLimit.truncated``;
- **seeds**: ``seed(s)`` then ``reset()`` seeds environment i with s + i, as
  ``DummyVecEnv`` does; so the adapter gives, step for step, what
  ``DummyVecEnv`` over single environments with the same seeds gives
  (observations, rewards as ``float32``, dones and infos; tested).

``make_vec_env("glance/Drive-v0", n_envs=64, map="c")`` builds one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from glance_rl.envs import DriveVectorEnv

class DriveVecEnv(VecEnv):
    """A :class:`glance_rl.DriveVectorEnv` as an SB3 ``VecEnv`` (module docstring)."""

    def __init__(self, venv: DriveVectorEnv) -> None:
        if not isinstance(venv, DriveVectorEnv):
            raise TypeError(
                f"DriveVecEnv adapts a glance_rl.DriveVectorEnv, not a {type(venv).__name__}"
            )
        self.venv = venv
        self._actions: np.ndarray | None = None
        self._codes: dict[int, str] = {}
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> VecEnvObs:
        if any(self._options):
            raise ValueError("glance environments take no reset options")
        if all(s is None for s in self._seeds):
            obs, info = self.venv.reset()
        else:
            if any(s is None for s in self._seeds):
                raise ValueError("give a seed for every environment or for none")
            obs, info = self.venv.reset(seed=[int(s) for s in self._seeds if s is not None])
        self.reset_infos = [
            {"state": self._code(s), "state_index": s} for s in info["state_index"].tolist()
        ]
        self._reset_seeds()
        self._reset_options()
        return obs

    def _code(self, s: int) -> str:
        """The printed state of index ``s`` (asked of the extension once per state)."""
        code = self._codes.get(s)
        if code is None:
            code = self._codes[s] = self.venv._core.state_code(s)
        return code

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait without step_async")
        actions, self._actions = self._actions, None
        core = self.venv._core
        obs, reward, terminated, truncated, info = core.step(
            actions.astype(np.int64, copy=False)
        )
        dones = terminated | truncated
        states = info["state_index"].tolist()
        off, red, sig = info["off_road"].tolist(), info["red_light"].tolist(), info["signal_entry"].tolist()
        trunc = (truncated & ~terminated).tolist()
        infos: list[dict[str, Any]] = [
            {
                "state": self._code(s),
                "state_index": s,
                "off_road": o,
                "red_light": r,
                "signal_entry": e,
                "TimeLimit.truncated": t,
            }
            for s, o, r, e, t in zip(states, off, red, sig, trunc)
        ]
        if "collision" in info:
            for d, c in zip(infos, info["collision"].tolist()):
                d["collision"] = c
        if dones.any():
            ended = np.flatnonzero(dones)
            reset_obs, reset_states = core.reset_at(ended.astype(np.int64))
            for k, i in enumerate(ended.tolist()):
                infos[i]["terminal_observation"] = obs[i].copy()
                s = int(reset_states[k])
                self.reset_infos[i] = {"state": self._code(s), "state_index": s}
            obs[ended] = reset_obs
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def _targets(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv._sub[i], attr_name) for i in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._targets(indices):
            setattr(self.venv._sub[i], attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        return [
            getattr(self.venv._sub[i], method_name)(*method_args, **method_kwargs)
            for i in self._targets(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper[Any, Any, Any, Any]], indices: VecEnvIndices = None
    ) -> list[bool]:
        # The environments are stepped in Rust: no Gymnasium wrapper is around them.
        return [False for _ in self._targets(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return [self.venv._core.rgb(i) for i in range(self.num_envs)]


def make_vec_env(
    env_id: str = "glance/Drive-v0",
    n_envs: int = 8,
    seed: int | None = None,
    **kwargs: Any,
) -> DriveVecEnv:
    """``n_envs`` environments of ``env_id`` (a registered ``glance/Drive…`` id)
    as an SB3 ``VecEnv``; ``kwargs`` are the environment's keywords. With
    ``seed``, the first ``reset()`` seeds environment i with ``seed + i``."""
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    if not isinstance(venv.unwrapped, DriveVectorEnv):
        raise ValueError(f"{env_id} has no native vector environment")
    out = DriveVecEnv(venv.unwrapped)
    if seed is not None:
        out.seed(seed)
    return out

