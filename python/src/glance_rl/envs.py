"""The Gymnasium environments: ``glance/Drive-v0``, its native vector
environment, and ``glance/DriveVisual-v0``.

Description
    The paper's grid world (SPEC §2–§6): a car on a one-cell-wide road network
    with signalised crossings sees the six cells ahead of it (``FL FF FR L F
    R``) and may attend one of them. It learns an augmented action: a motor
    action and where to look at the next step.

Action Space
    ``Discrete(28)``: index = motor × 7 + attention, motor in ``F TR TL N``
    (forward, turn right, turn left, stay) and attention in ``FL FF FR L F R N``
    (``N``: look nowhere). :func:`glance.decode_action` and
    :func:`glance.encode_action` convert.

Observation
    ``MultiDiscrete([2, 2, 2, 2, 2, 2, 3])``: the occupancy of ``FL FF FR L F R``
    (0 road, 1 building) and the sign index of the cell attended at the
    previous step: 0 nothing readable (the paper's digit 9), 1 red (2), 2 green
    (3). ``info["state"]`` is the seven-digit string as the paper prints it
    (``"1010002"``: one cell before a cross, light red) and
    ``info["state_index"]`` its index in 0–191.

Rewards
    The configured critic's: ``critic="rules"`` pays Table 2's rules (or a
    rules file), ``critic="traffic"`` pays consequences (moving, stopping, red
    lights, attention cost). Every reward is a keyword (``off_road_reward`` …).

Termination
    None: an episode is truncated after ``episode_steps`` steps (default 100),
    a time limit rather than a terminal state.

Presets
    The built-in maps ``a``–``d`` (``map="c"`` by default, the paper's Fig. 4
    world) or any map file (``map="my.toml"``); see :func:`glance.maps`.
"""

from __future__ import annotations

import operator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from glance import _core

OBSERVATION_NVEC = [2, 2, 2, 2, 2, 2, 3]
RENDER_MODES = ["rgb_array", "ansi"]


def _observation_space() -> spaces.MultiDiscrete:
    return spaces.MultiDiscrete(OBSERVATION_NVEC, dtype=np.int64)


def _check_render_mode(render_mode: str | None) -> None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(
            f"render_mode {render_mode!r} is not one of {', '.join(RENDER_MODES)} (or None)"
        )


def _check_options(options: dict | None) -> None:
    if options:
        raise ValueError(
            f"reset options {sorted(options)} are not understood: glance environments take none"
        )


def _restart_seed(env: gym.Env, seed: int | None, options: dict | None) -> int | None:
    """Gymnasium's reset bookkeeping for a single environment; the seed to
    restart the Rust streams with, or None to let them go on. Unseeded, the
    first reset draws one from Gymnasium's own generator."""
    gym.Env.reset(env, seed=seed)
    _check_options(options)
    if seed is None and not env._seeded:
        seed = int(env.np_random.integers(2**63))
    env._seeded = True
    return seed


class DriveEnv(gym.Env):
    """``glance/Drive-v0``: one environment of the paper's world.

    Keywords: any environment key of the configuration (``glance.ENV_KEYS``:
    ``map``, ``critic``, ``rules``, ``episode_steps``, ``light_flip_p`` and the
    ``*_reward`` keys), with the defaults and checks of ``glance config``.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **config: Any):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self._core = _core.Drive(config, 1, False, "glance/Drive-v0")
        self.action_space = spaces.Discrete(_core.N_ACTIONS)
        self.observation_space = _observation_space()
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = _restart_seed(self, seed, options)
        obs, states = self._core.reset(None if seed is None else [seed])
        return obs[0], _state_info(int(states[0]))

    def step(self, action):
        a = operator.index(action)
        obs, reward, terminated, truncated, info = self._core.step(
            np.array([a], dtype=np.int64)
        )
        out = _state_info(int(info["state_index"][0]))
        for key in ("off_road", "red_light", "signal_entry"):
            out[key] = bool(info[key][0])
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), out

    def render(self):
        if self.render_mode == "rgb_array":
            return self._core.rgb(0)
        if self.render_mode == "ansi":
            return self._core.ansi(0)
        return None

    @property
    def config_toml(self) -> str:
        """The resolved configuration, as ``glance train`` writes ``config.toml``."""
        return self._core.config_toml

    def pose(self) -> tuple[int, int, str]:
        """The agent's (row, column, heading)."""
        return self._core.pose(0)


def _state_info(index: int) -> dict[str, Any]:
    return {"state": _core.state_code(index), "state_index": index}


class DriveVectorEnv(VectorEnv):
    """``glance/Drive-v0`` × ``num_envs``, stepped in Rust in one call per batch.

    ``gym.make_vec("glance/Drive-v0", num_envs=N, vectorization_mode="vector_entry_point")``.
    Autoreset is next-step (``metadata["autoreset_mode"]``): the step after an
    episode's last one resets that environment, ignoring its action, and
    returns reward 0. ``info`` holds NumPy arrays (``state_index``,
    ``off_road``, ``red_light``, ``signal_entry``, each with its ``_key``
    mask); with ``info_strings=True`` also ``state``, the seven-digit strings.
    ``reset(seed=s)`` seeds environment i with ``s + i``, as Gymnasium's own
    vector environments do; a list gives one seed per environment.
    """

    metadata = {
        "render_modes": RENDER_MODES,
        "render_fps": 4,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        info_strings: bool = False,
        **config: Any,
    ):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self.num_envs = operator.index(num_envs)
        self._core = _core.Drive(config, self.num_envs, True, "glance/Drive-v0")
        self._info_strings = info_strings
        self.single_action_space = spaces.Discrete(_core.N_ACTIONS)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = _observation_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._seeded = False

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [operator.index(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"{len(seeds)} seeds for {self.num_envs} environments: give one seed per environment"
                )
            super().reset(seed=seeds[0])
        else:
            super().reset(seed=seed)
            if seed is None:
                seeds = (
                    None
                    if self._seeded
                    else [int(s) for s in self.np_random.integers(2**63, size=self.num_envs)]
                )
            else:
                seeds = [operator.index(seed) + i for i in range(self.num_envs)]
        _check_options(options)
        self._seeded = True
        obs, states = self._core.reset(seeds)
        info: dict[str, Any] = {"state_index": states, "_state_index": np.ones(self.num_envs, bool)}
        self._add_strings(info, states)
        return obs, info

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions of shape {actions.shape} and type {actions.dtype}: give {self.num_envs} integer actions"
            )
        obs, reward, terminated, truncated, info = self._core.step(
            actions.astype(np.int64, copy=False)
        )
        self._add_strings(info, info["state_index"])
        return obs, reward, terminated, truncated, info

    def _add_strings(self, info: dict, states: np.ndarray) -> None:
        if self._info_strings:
            info["state"] = np.array([_core.state_code(int(s)) for s in states], dtype=object)
            info["_state"] = info["_state_index"]

    def render(self):
        if self.render_mode == "rgb_array":
            return tuple(self._core.rgb(i) for i in range(self.num_envs))
        if self.render_mode == "ansi":
            return tuple(self._core.ansi(i) for i in range(self.num_envs))
        return None


class DriveVisualEnv(gym.Env):
    """``glance/DriveVisual-v0``: the same world seen through the visual loop.

    Observation: a dict of ``fovea``, the pixels of the area of interest the
    attention chose at the previous step (``uint8``, side × side × 3; zeros
    when it chose ``N``), and ``periphery``, the GIST vector of the whole
    field-of-view image (544 ``float32``). ``info["image"]`` holds that whole
    image, for those who want to cheat knowingly, and ``info["state"]`` the
    state the visual loop perceived (its recogniser can be wrong).

    Keywords: the environment keys of ``glance/Drive-v0``, plus
    ``bottom_up`` (the AOI at the saliency winner instead of the attended
    cell), ``train_images`` (scenes the recogniser is trained on first;
    default 1500) and ``classifier_seed``.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        bottom_up: bool = False,
        train_images: int | None = None,
        classifier_seed: int = 1,
        **config: Any,
    ):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self._core = _core.DriveVisual(config, bottom_up, train_images, classifier_seed)
        side = self._core.fovea_side
        self.action_space = spaces.Discrete(_core.N_ACTIONS)
        self.observation_space = spaces.Dict(
            {
                "fovea": spaces.Box(0, 255, (side, side, 3), np.uint8),
                "periphery": spaces.Box(
                    -np.inf, np.inf, (self._core.periphery_len,), np.float32
                ),
            }
        )
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, image, state = self._core.reset(_restart_seed(self, seed, options))
        info = _state_info(state)
        info["image"] = image
        return obs, info

    def step(self, action):
        obs, reward, truncated, image, info = self._core.step(operator.index(action))
        info["image"] = image
        return obs, reward, False, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self._core.rgb()
        if self.render_mode == "ansi":
            return self._core.ansi()
        return None


def register_envs() -> None:
    """Register ``glance/Drive-v0`` (with its vector entry point) and ``glance/DriveVisual-v0``."""
    if "glance/Drive-v0" not in gym.registry:
        gym.register(
            id="glance/Drive-v0",
            entry_point="glance.envs:DriveEnv",
            vector_entry_point="glance.envs:DriveVectorEnv",
        )
    if "glance/DriveVisual-v0" not in gym.registry:
        gym.register(id="glance/DriveVisual-v0", entry_point="glance.envs:DriveVisualEnv")
