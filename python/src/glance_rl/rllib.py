"""RLlib: the glance environments under a name RLlib's workers can make
(``pip install "glance-rl[rllib]"``).

RLlib builds environments in its own worker processes, where nothing has
imported ``glance_rl`` yet, so a Gymnasium id alone may be unknown there.
:func:`register_env` registers a creator with Ray's ``tune.registry`` that
imports ``glance_rl`` (registering the ids) and makes the environment from
RLlib's ``env_config`` (the environment's keywords)::

    from ray.rllib.algorithms.ppo import PPOConfig
    import glance_rl.rllib

    name = glance_rl.rllib.register_env("glance/Drive-c-traffic-v0")
    algo = PPOConfig().environment(name, env_config={"episode_steps": 50}).build_algo()
    algo.train()
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


def make(env_id: str, env_config: dict[str, Any] | None = None) -> gym.Env[Any, Any]:
    """``gym.make(env_id, **env_config)`` after importing ``glance_rl`` (what a
    worker runs). RLlib's ``EnvContext`` is a dict: its keys are the keywords."""
    import glance_rl  # noqa: F401  (registers the ids in this process)

    return gym.make(env_id, **dict(env_config or {}))


def register_env(env_id: str = "glance/Drive-v0", name: str | None = None) -> str:
    """Register ``env_id`` (any id of :func:`glance_rl.registry_ids`) with
    Ray's ``tune.registry`` under ``name`` (default: ``env_id`` itself) and
    return the name to give ``AlgorithmConfig.environment``."""
    import glance_rl
    from ray.tune.registry import register_env as ray_register_env

    if env_id not in glance_rl.registry_ids():
        raise ValueError(
            f"{env_id} is not a glance_rl id: give one of {', '.join(glance_rl.registry_ids())}"
        )
    name = name or env_id
    ray_register_env(name, lambda config: make(env_id, config))
    return name
