"""glance: learn where to look and what to do, from Python.

The paper "Interactive Learning of Top-down Attention Control and Motor
Actions" as Gymnasium environments and the Rust core:

- ``import glance`` registers ``glance/Drive-v0`` (with a native vector
  environment: ``gym.make_vec(..., vectorization_mode="vector_entry_point")``)
  and ``glance/DriveVisual-v0``;
- :func:`train` runs a whole training run in Rust and returns its metrics as
  columns, the learned rule table and the Q-table;
- :func:`saliency` and :func:`gist` run the early visual stage on any image;
- :func:`maps` lists the built-in maps; :func:`decode_action`,
  :func:`encode_action`, :func:`state_code` and :func:`state_index` convert
  between indices and the paper's names.

The GIL is released while Rust works; Rust errors arrive as ``ValueError``,
``FileNotFoundError`` … with the Rust message.
"""

from glance._core import (
    ATTENTIONS,
    ENV_KEYS,
    MOTORS,
    N_ACTIONS,
    N_STATES,
    decode_action,
    encode_action,
    maps,
    state_code,
    state_index,
)
from glance.api import Saliency, TrainResult, gist, saliency, train
from glance.envs import DriveEnv, DriveVectorEnv, DriveVisualEnv, register_envs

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
    "TrainResult",
    "decode_action",
    "encode_action",
    "gist",
    "maps",
    "register_envs",
    "saliency",
    "state_code",
    "state_index",
    "train",
]

register_envs()
