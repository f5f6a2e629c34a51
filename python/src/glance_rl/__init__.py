"""glance_rl: learn where to look and what to do, from Python.

The paper "Interactive Learning of Top-down Attention Control and Motor
Actions" as Gymnasium environments and the Rust core (the distribution
``glance-rl``; the import name is ``glance_rl`` so as not to clash with
OpenStack's ``glance``, and the Gymnasium ids keep the ``glance/`` namespace):

- ``import glance_rl`` registers ``glance/Drive-v0`` (with a native vector
  environment: ``gym.make_vec(..., vectorization_mode="vector_entry_point")``),
  ``glance/DriveVisual-v0`` and one id per built-in map and critic
  (:func:`registry_ids`); :func:`default_config` gives their keywords;
- :func:`train` runs a whole training run in Rust and returns its metrics as
  columns, the learned rule table and the Q-table;
- :func:`saliency` and :func:`gist` run the early visual stage on any image;
- :func:`maps` lists the built-in maps; :func:`decode_action`,
  :func:`encode_action`, :func:`state_code` and :func:`state_index` convert
  between indices and the paper's names (on worlds with road users, the
  environment's own ``action_name``, ``state_code`` and
  :func:`observation_code`);
- :mod:`glance_rl.sb3` (Stable-Baselines3's ``VecEnv`` over the native vector
  environment) and :mod:`glance_rl.rllib` (``register_env`` for RLlib).

The GIL is released while Rust works; Rust errors arrive as ``ValueError``,
``FileNotFoundError`` … with the Rust message. ``__version__`` is the Rust
crates' version.
"""

from glance_rl._core import (
    ATTENTIONS,
    ENV_KEYS,
    MOTORS,
    N_ACTIONS,
    N_STATES,
    __version__,
    decode_action,
    encode_action,
    maps,
    state_code,
    state_index,
)
from glance_rl.api import Saliency, TrainResult, gist, saliency, train
from glance_rl.envs import (
    DriveEnv,
    DriveVectorEnv,
    DriveVisualEnv,
    SubEnv,
    default_config,
    observation_code,
    register_envs,
    registry_ids,
)

__all__ = [
    "ATTENTIONS",
    "ENV_KEYS",
    "MOTORS",
    "N_ACTIONS",
    "N_STATES",
    "DriveEnv",
    "DriveVectorEnv",
    "DriveVisualEnv",
    "Saliency",
    "SubEnv",
    "TrainResult",
    "__version__",
    "decode_action",
    "default_config",
    "encode_action",
    "gist",
    "maps",
    "observation_code",
    "register_envs",
    "registry_ids",
    "saliency",
    "state_code",
    "state_index",
    "train",
]

register_envs()
