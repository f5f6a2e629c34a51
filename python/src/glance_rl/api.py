"""The Rust core's runs and image functions, with results Python tools read as they are."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from glance_rl import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover (Python 3.10: the backport, a dependency there)
    import tomli as tomllib


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` returns.

    Attributes:
        config: the resolved configuration (every key, as ``config.toml``).
        episodes: per learning episode, columns as in ``metrics.csv``
            (``pandas.DataFrame(result.episodes)``).
        evaluation: the greedy policy over ``eval_episodes`` episodes (with
            ``collisions`` on a world with road users, as ``evaluation.csv``).
        rules: the learned rule table (every visited state's greedy action), as columns.
        table2: which rows of the paper's Table 2 the greedy policy matches, as
            columns; on a world with road users (or with the bottleneck's
            sets) the rows of the run's rules (``rules/road-users.toml`` by
            default there), states and actions as the command line prints them.
        q: Q-values, states × actions (192 × 28 for the paper's states and
            actions; on a world with road users the road-user states, e.g.
            1216 × 28 on map e, the rows of ``DriveEnv``'s ``state_index``);
            ``states`` and ``actions`` name the axes.
        visits: updates per (state, action).
    """

    config: dict[str, Any]
    episodes: dict[str, np.ndarray]
    evaluation: dict[str, Any]
    rules: dict[str, Any]
    table2: dict[str, Any]
    q: np.ndarray
    visits: np.ndarray
    states: list[str]
    actions: list[str]

    def table2_recovered(self) -> bool:
        """Whether the greedy policy matches every row of Table 2 (of the run's rules)."""
        return all(self.table2["matched"])


def train(config: dict[str, Any] | None = None, *, progress: bool = False) -> TrainResult:
    """Learn with ``config`` (any keys of ``glance config``; the defaults are the
    paper's experiment), then evaluate the greedy policy. ``progress`` shows a
    progress bar on standard error. Ctrl-C stops the run (``KeyboardInterrupt``).

    Raises ``ValueError`` for a bad key or value, map or rules file,
    ``FileNotFoundError`` for a missing map or rules file, ``OverflowError``
    when the values diverge.
    """
    raw = _core.train(config, progress)
    raw["config"] = tomllib.loads(raw["config"])
    return TrainResult(**raw)


@dataclass(frozen=True)
class Saliency:
    """What :func:`saliency` returns.

    Attributes:
        map: the saliency map resampled to the image (height × width, in [0, 1]).
        fixations: the fixations in order, as columns ``x``, ``y`` (image
            pixels), ``value``, and the shares of ``intensity``, ``colour``
            and ``orientation``.
        level: the pyramid level the map was computed at.
        note: a remark when the image is too small for the standard levels, else ``None``.
    """

    map: np.ndarray
    fixations: dict[str, np.ndarray]
    level: int
    note: str | None


def saliency(
    image: np.ndarray, fixations: int = 5, normalization: str = "max-local"
) -> Saliency:
    """Itti–Koch bottom-up saliency of an RGB image (height × width × 3,
    ``uint8``) and its first ``fixations`` fixations. ``normalization`` is
    ``"max-local"`` or ``"iterative"``."""
    return Saliency(**_core.saliency(_rgb(image), fixations, normalization))


def gist(image: np.ndarray) -> np.ndarray:
    """The GIST vector (544 ``float32``) of an RGB image (height × width × 3, ``uint8``)."""
    return _core.gist(_rgb(image))


def _rgb(image: np.ndarray) -> np.ndarray:
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim != 3:
        raise ValueError(
            f"the image is a {a.dtype} array of shape {a.shape}: give height × width × 3 uint8 RGB"
        )
    return np.ascontiguousarray(a)
