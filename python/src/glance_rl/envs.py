"""The Gymnasium environments: ``glance/Drive-v0``, its native vector
environment, ``glance/DriveVisual-v0``, and one registered id per built-in map
and critic (:func:`registry_ids`).

Each class's docstring follows Gymnasium's environment template (description,
action and observation spaces, rewards, starting state, episode end,
arguments, registered ids, version history); ``docs/python.md`` holds the same
text.
"""

from __future__ import annotations

import copy
import operator
import sys
from collections.abc import Mapping, Sequence
from typing import Any, SupportsIndex

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from glance_rl import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover (Python 3.10: the backport, a dependency there)
    import tomli as tomllib

#: The observation's nvec on a map without road users: the paper's seven digits.
OBSERVATION_NVEC = [2, 2, 2, 2, 2, 2, 3]
#: The location integer of an attention slot on a world with road users:
#: ``FL FF FR L F R``, then ``N`` (6) for a slot nothing was attended in.
LOCATIONS: tuple[str, ...] = ("FL", "FF", "FR", "L", "F", "R", "N")
#: The content integer of an attended cell on a world with road users, and
#: the digit the command line prints for it: nothing (9), a red light (2), a
#: green light (3), a car (4), a pedestrian (5).
CONTENTS: tuple[str, ...] = ("nothing", "red", "green", "car", "pedestrian")
CONTENT_DIGITS: tuple[str, ...] = ("9", "2", "3", "4", "5")
RENDER_MODES = ["rgb_array", "ansi"]
#: The keys that shape an environment (world, critic, episode length).
ENV_KEYS: tuple[str, ...] = tuple(_core.ENV_KEYS)
#: What ``glance/DriveVisual-v0`` takes besides :data:`ENV_KEYS`.
VISUAL_KEYS: tuple[str, ...] = ("bottom_up", "train_images", "classifier_seed")
#: The critics a registered id names.
CRITICS: tuple[str, ...] = ("rules", "traffic")
#: The largest value a GIST component can take: the Gabor amplitudes of an
#: image in [0, 1] stay below 1.2, the colour magnitudes |C − S| of
#: opponencies in [−1, 1] below 2 and the intensity ones below 1 (docs/python.md).
PERIPHERY_HIGH = 2.0

DRIVE_ID = "glance/Drive-v0"
VISUAL_ID = "glance/DriveVisual-v0"


def _check_render_mode(render_mode: str | None) -> None:
    if render_mode == "human":
        raise ValueError(
            "render_mode 'human' is not supported: glance_rl opens no window. Use "
            "render_mode='rgb_array' and show the frames (matplotlib, "
            "gymnasium.wrappers.HumanRendering with pygame), or 'ansi' and print them"
        )
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(
            f"render_mode {render_mode!r} is not one of {', '.join(RENDER_MODES)} (or None)"
        )


def _check_options(options: dict[str, Any] | None) -> None:
    if options:
        raise ValueError(
            f"reset options {sorted(options)} are not understood: glance environments take none"
        )


def _seed(seed: Any, name: str = "seed") -> int:
    """A seed as a Python int (NumPy integers too), or the error naming it."""
    if isinstance(seed, (bool, np.bool_)) or not hasattr(seed, "__index__"):
        raise TypeError(f"{name} = {seed!r}: give an integer")
    s = operator.index(seed)
    if s < 0:
        raise ValueError(f"{name} = {s}: give an integer ≥ 0")
    if s >= 2**64:
        raise OverflowError(f"{name} = {s} is too large: at most {2**64 - 1}")
    return s


def _action(action: Any, n: int = _core.N_ACTIONS) -> int:
    """An action index below ``n`` (NumPy integers and 0-d arrays too), or the error naming it."""
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    if isinstance(action, (bool, np.bool_)) or not hasattr(action, "__index__"):
        raise TypeError(f"action = {action!r}: give an integer action, 0 to {n - 1}")
    a = operator.index(action)
    if not 0 <= a < n:
        layout = "motor × 7 + attention" if n == _core.N_ACTIONS else f"motor × {n // 4} + attention set"
        raise ValueError(f"action {a} is not an action: actions are 0 to {n - 1} ({layout})")
    return a


def _restart_seed(env: Any, seed: Any, options: dict[str, Any] | None) -> int | None:
    """Gymnasium's reset bookkeeping for a single environment; the seed to
    restart the Rust streams with, or None to let them go on. Unseeded, the
    first reset draws one from Gymnasium's own generator."""
    restart: int | None = None if seed is None else _seed(seed)
    gym.Env.reset(env, seed=restart)
    _check_options(options)
    if restart is None and not env._seeded:
        restart = int(env.np_random.integers(2**63))
    env._seeded = True
    return restart


def default_config(env_id: str = DRIVE_ID) -> dict[str, Any]:
    """Every keyword of ``env_id``'s environments with its default, as a dict
    (``config=`` takes it back). ``light_flip_p`` is ``None``: the map's own,
    else 0.1; ``rules`` is ``""``: the paper's Table 2."""
    table = tomllib.loads(_core.default_config_toml())
    out: dict[str, Any] = {k: table.get(k) for k in ENV_KEYS}
    spec = gym.spec(env_id)
    for k, v in spec.kwargs.items():
        if k in out:
            out[k] = v
    if spec.entry_point == "glance_rl.envs:DriveVisualEnv":
        out.update(bottom_up=False, train_images=1500, classifier_seed=1)
    elif spec.entry_point != "glance_rl.envs:DriveEnv":
        raise ValueError(f"{env_id} is not a glance environment")
    return out


def _merged(what: str, config: Mapping[str, Any] | None, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``config`` and the keyword arguments as one dict (a key given both ways
    with two values is refused)."""
    if config is None:
        return kwargs
    if not isinstance(config, Mapping):
        raise TypeError(f"{what}: config is a dict of keywords, not a {type(config).__name__}")
    for k, v in kwargs.items():
        if k in config and config[k] != v:
            raise TypeError(
                f"{what}: {k} is given twice, {config[k]!r} in config and {v!r} as a keyword"
            )
    return {**config, **kwargs}


def _resolved(config_toml: str, keys: Sequence[str]) -> dict[str, Any]:
    table = tomllib.loads(config_toml)
    return {k: table.get(k) for k in keys}


class _SpecWithLength:
    """``spec`` as Gymnasium's ``make`` sets it, with ``max_episode_steps`` the
    environment's own episode length when no time limit was asked for (the
    environment truncates its episodes itself; no ``TimeLimit`` is registered)."""

    _spec: EnvSpec | None = None

    @property
    def spec(self) -> EnvSpec | None:
        return self._spec

    @spec.setter
    def spec(self, spec: EnvSpec | None) -> None:
        if spec is not None and spec.max_episode_steps is None:
            spec = copy.copy(spec)
            spec.max_episode_steps = int(self.episode_steps)  # type: ignore[attr-defined]
        self._spec = spec


class DriveEnv(_SpecWithLength, gym.Env[np.ndarray, np.int64]):
    """``glance/Drive-v0``: the paper's grid world, one car learning where to look and what to do.

    ## Description

    The world of "Interactive Learning of Top-down Attention Control and Motor
    Actions" (docs/model.md): a car on a one-cell-wide road network with
    signalised crossings sees the six cells ahead of it (``FL FF FR L F R``)
    and may attend one of them; only an attended cell's traffic light is read.
    It learns an augmented action: a motor action and where to look at the
    next step. Map ``e`` adds cars and pedestrians (docs/road-users.md), and
    ``cars=N`` adds cars to any map. With road users what is on a cell (a
    light's colour, a car, a pedestrian) is seen only through attention, and
    the observation says where each thing was seen: it is the state the
    command line learns there (the road-user state below), and the agent
    may attend sets of cells (``attention_cells=k``) or be the oracle.

    ## Action Space

    ``Discrete(28)``: index = motor × 7 + attention, motor in ``F TR TL N``
    (forward, turn right, turn left, stay) and attention in ``FL FF FR L F R N``
    (``N``: look nowhere). :func:`glance_rl.decode_action` and
    :func:`glance_rl.encode_action` convert. On a world with road users and
    ``attention_cells=k``: ``Discrete(4 × C)``, index = motor × C + set, the C
    attention sets of at most k cells (by size, each size in field-of-view
    order, then the empty set: k = 1 is the 28 above, k = 2 gives 88, k = 3
    168); ``attention="oracle"``: ``Discrete(4)``, the motor actions alone.
    ``env.unwrapped.action_name(a)`` (``"F+FR"``, ``"N+F+FR"``) and
    ``action_index(name)`` convert.

    ## Observation Space

    On a map without road users (``a``–``d``): ``MultiDiscrete([2, 2, 2, 2, 2,
    2, 3])``, ``int64``: the occupancy of ``FL FF FR L F R`` (0 road, 1
    building) and the sign index of the cell attended at the previous step: 0
    nothing readable (the paper's digit 9), 1 red (2), 2 green (3).
    ``info["state"]`` is the seven-digit string as the paper prints it
    (``"1010002"``: one cell before a cross, light red), ``info["state_index"]``
    its index in 0–191.

    On a world with road users (map ``e``, or ``cars``/``pedestrian_p`` above
    0): the road-user state, ``MultiDiscrete([2] * 6 + [7, 5] * k)``,
    ``int64``: the six occupancy integers, then one pair per attention slot
    (k slots, k = ``attention_cells``, default 1): the location attended at
    the previous step (0–5 for ``FL FF FR L F R``, :data:`LOCATIONS`; 6 for a
    slot left empty) and what is on it (:data:`CONTENTS`: 0 nothing, 1 red
    light, 2 green light, 3 car, 4 pedestrian; the command line's digits 9, 2,
    3, 4, 5). Attended cells fill the slots in field-of-view order; the first
    observation of an episode attends nothing (every slot ``[6, 0]``). With
    ``attention="oracle"``: ``MultiDiscrete([2] * 6 + [5] * 6)``, the content
    of each of the six cells. ``info["state"]`` is the state as ``glance
    train`` prints it (``"1010002@FR"``: red light at ``FR``; ``"0001014@F"``:
    a car ahead; ``"1011019"``: nothing attended; ``"1010002@FR,4@F"`` for two
    cells) and ``info["state_index"]`` its index, as in the command line's
    Q-table.

    After a step ``info["off_road"]``, ``info["red_light"]``,
    ``info["signal_entry"]`` (and, on a world with road users,
    ``info["collision"]``) say what the move did.

    ## Rewards

    The configured critic's. ``critic="rules"`` (default) pays Table 2's rules
    (``rules/table2.toml``, or a rules file ``rules=``): the rule's reward (2 or
    3) for its action in its state, ``wrong_rule_reward`` (−1) for another
    action there, ``default_reward`` (0) in a state no rule names.
    ``critic="traffic"`` pays consequences: ``move_reward`` (1) for a legal
    move, ``stop_reward`` (−0.5) for waiting, ``red_light_reward`` (−10) added
    for running a red light, ``attention_reward`` (−0.05) added per cell
    looked at (none for the oracle). Under both, an illegal move earns
    ``off_road_reward`` (−2) alone, and a collision with a car or a pedestrian
    ``collision_reward`` (−20) alone. On a world with road users the rule
    critic's default rules are ``rules/road-users.toml`` (over the road-user
    states, as the command line's rule critic there); it takes one cell
    (``attention_cells=1``).

    ## Starting State

    A start pose drawn uniformly (the map's ``S`` cells, else every road pose),
    light phases drawn at random; the first observation attends nothing (its
    sign index is 0).

    ## Episode End

    No terminal state (``terminated`` is always ``False``): an episode is
    truncated after ``episode_steps`` steps (default 100), a time limit of the
    environment's own; ``spec.max_episode_steps`` equals it.

    ## Arguments

    ``gym.make("glance/Drive-v0", render_mode=None, config=None, **keywords)``,
    keywords and ``config`` (a dict, e.g. :func:`default_config`) being the
    environment keys of the configuration (:data:`ENV_KEYS`), with the defaults
    and checks of ``glance config``: ``map="c"`` (``a``–``e`` or a map file),
    ``critic="rules"``, ``rules=""`` (Table 2), ``episode_steps=100``,
    ``light_flip_p=None`` (the map's, else 0.1), ``off_road_reward=-2``,
    ``wrong_rule_reward=-1``, ``default_reward=0``, ``move_reward=1``,
    ``stop_reward=-0.5``, ``red_light_reward=-10``, ``attention_reward=-0.05``,
    and the road-user keys ``cars=None``, ``car_red_run_p=None``,
    ``pedestrian_p=None`` (unset: the map's own; ``cars=4`` puts four cars on
    any map, ``pedestrian_p`` needs crossing cells), ``collision_reward=-20``,
    and the sight on a world with road users: ``attention_cells=1`` (0–6, with
    the traffic critic above 1) and ``attention="learned"`` (or ``"oracle"``;
    the baselines ``"random"``, ``"F"`` … are a learner's and refused; on
    maps without road users only the defaults). Learning keys (``alpha`` …)
    are refused with a ``TypeError`` that sends them to
    :func:`glance_rl.train`. ``render_mode``: ``"rgb_array"`` (the map
    top-down with the agent, its field of view and the attended cells, cars
    and pedestrians), ``"ansi"`` (the same as coloured text, cars ``c`` and
    pedestrians ``p``) or ``None``; ``"human"`` is refused.
    ``env.unwrapped.config`` reads the resolved keys back.

    ## Registered ids

    ``glance/Drive-v0`` (map c, rule critic: the paper's experiment) and
    ``glance/Drive-{map}-{critic}-v0`` for every built-in map ``a``–``e`` and
    critic ``rules``, ``traffic`` (:func:`registry_ids`; map ``e``'s are
    ``glance/Drive-e-rules-v0`` and ``glance/Drive-e-traffic-v0``); each also
    has the native vector entry point, :class:`DriveVectorEnv`.

    ## Version History

    * v0: the paper's world (issue #14 added the per-map ids, ``config=``,
      pickling and ``spec.max_episode_steps``; issue #15 the road users, their
      state as the observation on worlds with them, the sight keys and
      ``glance/Drive-e-rules-v0``).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        config: Mapping[str, Any] | None = None,
        **keywords: Any,
    ) -> None:
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self._core = _core.Drive(_merged(DRIVE_ID, config, keywords), 1, False, DRIVE_ID)
        self.action_space = spaces.Discrete(self._core.n_actions)
        self.observation_space = spaces.MultiDiscrete(self._core.observation_nvec, dtype=np.int64)
        self._seeded = False

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Every keyword with its default (:func:`default_config`)."""
        return default_config(DRIVE_ID)

    @property
    def config(self) -> dict[str, Any]:
        """The resolved environment keys (the map's ``light_flip_p`` filled in)."""
        return _resolved(self._core.config_toml, ENV_KEYS)

    @property
    def config_toml(self) -> str:
        """The resolved configuration, as ``glance train`` writes ``config.toml``."""
        return self._core.config_toml

    @property
    def episode_steps(self) -> int:
        """Steps per episode: the time limit."""
        return self._core.episode_steps

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = _restart_seed(self, seed, options)
        obs, states = self._core.reset(None if seed is None else [seed])
        return obs[0], _state_info(self._core, int(states[0]))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._core.step(
            np.array([_action(action, self._core.n_actions)], dtype=np.int64)
        )
        out = _state_info(self._core, int(info["state_index"][0]))
        for key in ("off_road", "red_light", "signal_entry", "collision"):
            if key in info:
                out[key] = bool(info[key][0])
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), out

    def render(self) -> Any:
        if self.render_mode == "rgb_array":
            return self._core.rgb(0)
        if self.render_mode == "ansi":
            return self._core.ansi(0)
        return None

    def pose(self) -> tuple[int, int, str]:
        """The agent's (row, column, heading)."""
        return self._core.pose(0)

    def field_of_view(self) -> list[tuple[int, int]]:
        """The cells ``FL FF FR L F R`` as (row, column)."""
        return self._core.field_of_view(0)

    @property
    def road_users(self) -> bool:
        """Whether the world has road users: then the observation is the road-user state."""
        return self._core.road_users

    def action_name(self, action: Any) -> str:
        """The name of an action of this environment's space (``"F+FR"``, ``"N+F+FR"``)."""
        return self._core.action_name(_action(action, self._core.n_actions))

    def action_index(self, name: str) -> int:
        """The action named ``name`` (:meth:`action_name`)."""
        return self._core.action_index(name)

    def state_code(self, index: Any) -> str:
        """A state index as ``glance train`` prints it (``info["state"]``)."""
        return self._core.state_code(index)

    def state_index(self, code: str) -> int:
        """The index of a printed state (:meth:`state_code`)."""
        return self._core.state_index(code)


def _state_info(core: _core.Drive, index: int) -> dict[str, Any]:
    return {"state": core.state_code(index), "state_index": index}


def observation_code(obs: Any, oracle: bool = False) -> str:
    """An observation of :class:`DriveEnv` as ``glance train`` prints its
    state: ``"1010002"`` (seven integers, a map without road users),
    ``"1010002@FR"`` or ``"1010002@FR,4@F"`` (the road-user state; ``"1011019"``
    when nothing was attended), or with ``oracle`` the six contents after the
    occupancy (``"101000992999"``). Decoded in Python from the documented
    observation space (:class:`DriveEnv`), not asked of the extension."""
    o = [int(x) for x in np.asarray(obs).reshape(-1)]
    occ = "".join(str(x) for x in o[:6])
    if oracle:
        return occ + "".join(CONTENT_DIGITS[x] for x in o[6:])
    if len(o) == 7:
        return occ + "923"[o[6]]
    cells = [
        f"{CONTENT_DIGITS[o[i + 1]]}@{LOCATIONS[o[i]]}"
        for i in range(6, len(o), 2)
        if o[i] != LOCATIONS.index("N")
    ]
    return occ + (",".join(cells) if cells else "9")


class SubEnv:
    """Environment ``i`` of a :class:`DriveVectorEnv`, as its ``call``,
    ``get_attr`` and ``set_attr`` see it (there is no Python object per
    environment: they are stepped in Rust). It has what a single
    :class:`DriveEnv` has that differs per environment or describes one:
    ``pose()``, ``field_of_view()``, ``render()``, ``config``,
    ``episode_steps``, ``render_mode``, ``spec``, ``metadata``, the single
    ``action_space`` and ``observation_space``; other attributes set with
    ``set_attr`` are kept per environment."""

    _venv: DriveVectorEnv
    index: int

    def __init__(self, venv: DriveVectorEnv, index: int) -> None:
        object.__setattr__(self, "_venv", venv)
        object.__setattr__(self, "index", index)

    def __setattr__(self, name: str, value: Any) -> None:
        if hasattr(type(self), name) or name == "index":
            raise AttributeError(
                f"{name} of a native vector environment's environment cannot be set "
                "(it is the same for all of them, or read from Rust)"
            )
        object.__setattr__(self, name, value)

    def pose(self) -> tuple[int, int, str]:
        """The agent's (row, column, heading)."""
        return self._venv._core.pose(self.index)

    def field_of_view(self) -> list[tuple[int, int]]:
        """The cells ``FL FF FR L F R`` as (row, column)."""
        return self._venv._core.field_of_view(self.index)

    def render(self) -> Any:
        """This environment drawn as the vector environment's ``render_mode`` asks."""
        mode = self._venv.render_mode
        if mode == "rgb_array":
            return self._venv._core.rgb(self.index)
        if mode == "ansi":
            return self._venv._core.ansi(self.index)
        return None

    @property
    def config(self) -> dict[str, Any]:
        return self._venv.config

    @property
    def episode_steps(self) -> int:
        return self._venv.episode_steps

    @property
    def render_mode(self) -> str | None:
        return self._venv.render_mode

    @property
    def spec(self) -> EnvSpec | None:
        return self._venv.spec

    @property
    def metadata(self) -> dict[str, Any]:
        return DriveEnv.metadata

    @property
    def action_space(self) -> gym.Space[Any]:
        return self._venv.single_action_space

    @property
    def observation_space(self) -> gym.Space[Any]:
        return self._venv.single_observation_space


class DriveVectorEnv(_SpecWithLength, VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``glance/Drive-v0`` × ``num_envs``, stepped in Rust in one call per batch.

    ## Description

    :class:`DriveEnv`'s world, ``num_envs`` copies with a random stream each,
    all stepped in one Rust call with the GIL released (NumPy arrays in and
    out): ``gym.make_vec("glance/Drive-v0", num_envs=N,
    vectorization_mode="vector_entry_point")`` (every registered ``Drive`` id
    has it).

    ## Action Space

    ``MultiDiscrete([28] * N)``: one action per environment (integers); on a
    world with road users, :class:`DriveEnv`'s action count of the sight (88
    for ``attention_cells=2``, 4 for the oracle) per environment.

    ## Observation Space

    ``MultiDiscrete`` of shape (N, 7): one row per environment, as
    :class:`DriveEnv`'s; on a world with road users the road-user state,
    shape (N, 6 + 2k) (N × 12 for the oracle), each row what a single
    :class:`DriveEnv` with that seed observes. ``info`` holds NumPy arrays
    (``state_index``, ``off_road``, ``red_light``, ``signal_entry`` and, on a
    map with road users, ``collision``, each with its ``_key`` mask); with
    ``info_strings=True`` also ``state``, the states as the command line
    prints them.

    ## Rewards

    As :class:`DriveEnv`'s, one per environment.

    ## Starting State

    As :class:`DriveEnv`'s. ``reset(seed=s)`` seeds environment i with
    ``s + i``, as Gymnasium's own vector environments do; a list gives one
    seed per environment.

    ## Episode End

    Truncation after ``episode_steps`` steps, never termination. Autoreset is
    next-step (``metadata["autoreset_mode"]``): the step after an episode's
    last one resets that environment, ignoring its action, and returns reward
    0 (:class:`glance_rl.sb3.DriveVecEnv` converts to SB3's same-step reset).

    ## Arguments

    ``num_envs=1``, ``render_mode`` (a tuple of frames, one per environment),
    ``info_strings=False``, ``config`` and the keywords of :class:`DriveEnv`.
    ``call(name, *args, **kwargs)``, ``get_attr(name)`` and
    ``set_attr(name, values)`` reach each environment as a :class:`SubEnv`.

    ## Registered ids

    The vector entry point of every ``glance/Drive…`` id (:func:`registry_ids`).

    ## Version History

    * v0: as :class:`DriveEnv` (issue #14 added ``call``, ``get_attr``,
      ``set_attr``, pickling and ``spec.max_episode_steps``; issue #15 the
      road-user state and the sight keys).
    """

    metadata = {
        "render_modes": RENDER_MODES,
        "render_fps": 4,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: SupportsIndex = 1,
        render_mode: str | None = None,
        info_strings: bool = False,
        config: Mapping[str, Any] | None = None,
        **keywords: Any,
    ) -> None:
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self._core = _core.Drive(_merged(DRIVE_ID, config, keywords), num_envs, True, DRIVE_ID)
        self.num_envs = self._core.num_envs
        self._info_strings = bool(info_strings)
        self.single_action_space = spaces.Discrete(self._core.n_actions)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = spaces.MultiDiscrete(
            self._core.observation_nvec, dtype=np.int64
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._sub = tuple(SubEnv(self, i) for i in range(self.num_envs))
        self._seeded = False

    @property
    def config(self) -> dict[str, Any]:
        """The resolved environment keys."""
        return _resolved(self._core.config_toml, ENV_KEYS)

    @property
    def episode_steps(self) -> int:
        """Steps per episode: the time limit."""
        return self._core.episode_steps

    def reset(
        self,
        *,
        seed: int | Sequence[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seeds: list[int] | None
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"{len(seeds)} seeds for {self.num_envs} environments: give one seed per environment"
                )
            super().reset(seed=seeds[0])
        elif seed is None:
            super().reset(seed=None)
            seeds = (
                None
                if self._seeded
                else [int(s) for s in self.np_random.integers(2**63, size=self.num_envs)]
            )
        else:
            first = _seed(seed)
            super().reset(seed=first)
            seeds = [_seed(first + i, f"seed + {i}") for i in range(self.num_envs)]
        _check_options(options)
        self._seeded = True
        obs, states = self._core.reset(seeds)
        info: dict[str, Any] = {"state_index": states, "_state_index": np.ones(self.num_envs, bool)}
        self._add_strings(info, states)
        return obs, info

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions of shape {actions.shape} and type {actions.dtype}: give {self.num_envs} integer actions"
            )
        n = self._core.n_actions
        if actions.dtype != np.int64 and (
            actions.min(initial=0) < 0 or actions.max(initial=0) >= n
        ):
            _action(actions[(actions < 0) | (actions >= n)][0], n)
        obs, reward, terminated, truncated, info = self._core.step(
            actions.astype(np.int64, copy=False)
        )
        self._add_strings(info, info["state_index"])
        return obs, reward, terminated, truncated, info

    @property
    def road_users(self) -> bool:
        """Whether the world has road users: then the observation is the road-user state."""
        return self._core.road_users

    def action_name(self, action: Any) -> str:
        """The name of an action of the single action space (:meth:`DriveEnv.action_name`)."""
        return self._core.action_name(_action(action, self._core.n_actions))

    def state_code(self, index: Any) -> str:
        """A state index as ``glance train`` prints it (:meth:`DriveEnv.state_code`)."""
        return self._core.state_code(index)

    def _add_strings(self, info: dict[str, Any], states: np.ndarray) -> None:
        if self._info_strings:
            info["state"] = np.array([self._core.state_code(int(s)) for s in states], dtype=object)
            info["_state"] = info["_state_index"]

    def render(self) -> tuple[Any, ...] | None:
        if self.render_mode is None:
            return None
        return tuple(e.render() for e in self._sub)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name`` of every environment (a :class:`SubEnv`): called with the
        arguments when it is a method, else its value."""
        out = []
        for e in self._sub:
            attr = getattr(e, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of every environment."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` on every environment: ``values`` one per environment
        (a list or tuple) or one value for all."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(
                f"{len(values)} values of {name} for {self.num_envs} environments: give one per environment"
            )
        for e, v in zip(self._sub, values):
            setattr(e, name, v)


class DriveVisualEnv(_SpecWithLength, gym.Env[dict[str, Any], np.int64]):
    """``glance/DriveVisual-v0``: the same world seen through the visual loop.

    ## Description

    :class:`DriveEnv`'s world, but the agent sees pixels: each step renders
    the six field-of-view cells (96 × 64, with the sensor's noise and
    distractors), and what the attention lets through is the observation
    (docs/visual.md). The state the visual loop perceives (its recogniser can be
    wrong) is what the critic judges. On a world with road users (map ``e``,
    or ``cars``/``pedestrian_p`` above 0) the sensor also draws the cars,
    crossings and pedestrians on the road cells, the recogniser learns car and
    pedestrian, and the perceived state is the road-user state of one attended
    cell, as ``glance train --world visual`` learns there (docs/road-users.md).

    ## Action Space

    ``Discrete(28)``, as :class:`DriveEnv`'s (on a world with road users, its
    sets of one cell: the same 28).

    ## Observation Space

    ``Dict(fovea=Box(0, 255, (48, 48, 3), uint8), periphery=Box(0, 2, (544,),
    float32))``: ``fovea`` the pixels of the area of interest the attention
    chose at the previous step (zeros when it chose ``N``), ``periphery`` the
    GIST vector of the whole image (every component in [0, 2]; see
    :data:`PERIPHERY_HIGH`). ``info["image"]`` holds the whole image (for
    those who want to cheat knowingly), ``info["state"]`` the perceived state
    as :class:`DriveEnv` prints it (``"1010002"``; on a world with road users
    the road-user state, ``"1010002@FR"``, ``"0001014@F"``) and
    ``info["state_index"]`` its index (``env.unwrapped.state_code(i)`` and
    ``state_index(code)`` convert). After a step ``info["off_road"]``,
    ``info["red_light"]``, ``info["signal_entry"]`` (and, on a world with road
    users, ``info["collision"]``) say what the move did.

    ## Rewards

    As :class:`DriveEnv`'s, of the perceived state.

    ## Starting State

    As :class:`DriveEnv`'s; ``reset(seed=s)`` also restarts the frames' noise.

    ## Episode End

    Truncation after ``episode_steps`` steps, never termination.

    ## Arguments

    The arguments of :class:`DriveEnv` (one attended cell only:
    ``attention_cells=1``, ``attention="learned"``), plus ``bottom_up=False``
    (the AOI at the saliency winner instead of the attended cell),
    ``train_images=1500`` (rendered scenes the recogniser and layout reader
    are trained on when the environment is made; shared by copies in one
    process) and ``classifier_seed=1``; ``config=`` takes these too.

    ## Registered ids

    ``glance/DriveVisual-v0`` (map c, rule critic) and
    ``glance/DriveVisual-{map}-{critic}-v0`` for every built-in map and
    critic, map ``e`` included (``glance/DriveVisual-e-traffic-v0``).

    ## Version History

    * v0: the visual loop (issue #14 bounded the periphery's Box, added the
      per-map ids, ``config=`` and pickling; issue #15 the road users).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        bottom_up: bool = False,
        train_images: SupportsIndex | None = None,
        classifier_seed: SupportsIndex | None = None,
        config: Mapping[str, Any] | None = None,
        **keywords: Any,
    ) -> None:
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        merged = _merged(VISUAL_ID, config, keywords)
        bottom_up = bool(merged.pop("bottom_up", bottom_up))
        train_images = merged.pop("train_images", train_images)
        classifier_seed = merged.pop("classifier_seed", classifier_seed)
        self._core = _core.DriveVisual(merged, bottom_up, train_images, classifier_seed)
        self._visual = {
            "bottom_up": bottom_up,
            "train_images": self._core.train_images,
            "classifier_seed": self._core.classifier_seed,
        }
        side = self._core.fovea_side
        self.action_space = spaces.Discrete(_core.N_ACTIONS)
        self.observation_space = spaces.Dict(
            {
                "fovea": spaces.Box(0, 255, (side, side, 3), np.uint8),
                "periphery": spaces.Box(
                    0.0, PERIPHERY_HIGH, (self._core.periphery_len,), np.float32
                ),
            }
        )
        self._seeded = False

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Every keyword with its default (:func:`default_config`)."""
        return default_config(VISUAL_ID)

    @property
    def config(self) -> dict[str, Any]:
        """The resolved environment keys and the visual ones."""
        return {**_resolved(self._core.config_toml, ENV_KEYS), **self._visual}

    @property
    def episode_steps(self) -> int:
        """Steps per episode: the time limit."""
        return self._core.episode_steps

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, image, state = self._core.reset(_restart_seed(self, seed, options))
        info = {"state": self._core.state_code(state), "state_index": state}
        info["image"] = image
        return obs, info

    def step(
        self, action: Any
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, truncated, image, info = self._core.step(_action(action))
        info["image"] = image
        return obs, reward, False, truncated, info

    def render(self) -> Any:
        if self.render_mode == "rgb_array":
            return self._core.rgb()
        if self.render_mode == "ansi":
            return self._core.ansi()
        return None

    def pose(self) -> tuple[int, int, str]:
        """The agent's (row, column, heading)."""
        return self._core.pose()

    @property
    def road_users(self) -> bool:
        """Whether the world has road users: they are rendered, and the state
        is the road-user state of one attended cell."""
        return self._core.road_users

    def state_code(self, index: Any) -> str:
        """A state index as ``glance train`` prints it (:meth:`DriveEnv.state_code`)."""
        return self._core.state_code(index)

    def state_index(self, code: str) -> int:
        """The index of a printed state (:meth:`state_code`)."""
        return self._core.state_index(code)


def _map_names() -> list[str]:
    return [m["name"] for m in _core.maps()]


def registry_ids() -> list[str]:
    """Every id glance_rl registers: ``glance/Drive-v0`` and
    ``glance/DriveVisual-v0`` (map c, rule critic: the paper's), then
    ``glance/Drive-{map}-{critic}-v0`` and ``glance/DriveVisual-{map}-{critic}-v0``
    for every built-in map and critic. On map ``e`` (road users) both observe
    the road-user state, and its ``rules`` ids pay the rules of
    ``rules/road-users.toml`` over it."""
    ids = [DRIVE_ID, VISUAL_ID]
    for kind in ("Drive", "DriveVisual"):
        for m in _core.maps():
            for c in CRITICS:
                ids.append(f"glance/{kind}-{m['name']}-{c}-v0")
    return ids


def register_envs() -> None:
    """Register every id of :func:`registry_ids` (once): the ``Drive`` ones
    with the native vector entry point. None has a registered ``TimeLimit``:
    the environments truncate their episodes themselves, and
    ``spec.max_episode_steps`` is their ``episode_steps``."""
    drive: dict[str, Any] = {
        "entry_point": "glance_rl.envs:DriveEnv",
        "vector_entry_point": "glance_rl.envs:DriveVectorEnv",
    }
    visual: dict[str, Any] = {"entry_point": "glance_rl.envs:DriveVisualEnv"}
    for env_id in registry_ids():
        if env_id in gym.registry:
            continue
        name = env_id.split("/")[1]
        parts = name.removesuffix("-v0").split("-")
        kwargs = {"map": parts[1], "critic": parts[2]} if len(parts) == 3 else {}
        gym.register(id=env_id, kwargs=kwargs, **(drive if parts[0] == "Drive" else visual))
