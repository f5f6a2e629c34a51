"""The package as a typed client uses it: checked by `mypy --strict`
(test_typing.py) and run by pytest."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import glance_rl
from glance_rl import _core


def test_a_typed_client_gets_typed_answers() -> None:
    version: str = glance_rl.__version__
    assert version
    env: glance_rl.DriveEnv = glance_rl.DriveEnv(map="a", config={"critic": "traffic"})
    obs, info = env.reset(seed=1)
    first: npt.NDArray[np.int64] = obs
    assert first.shape == (7,)
    reward_sum = 0.0
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(glance_rl.encode_action("F", "FR"))
        reward_sum += reward
        assert not terminated
    state: str = info["state"]
    assert glance_rl.state_code(glance_rl.state_index(state)) == state
    motor, attention = glance_rl.decode_action(27)
    assert (motor, attention) == ("N", "N")
    config: dict[str, Any] = env.config
    assert config["critic"] == "traffic"
    ids: list[str] = glance_rl.registry_ids()
    assert "glance/Drive-a-rules-v0" in ids
    defaults: dict[str, Any] = glance_rl.default_config()
    assert defaults["episode_steps"] == 100


def test_a_typed_client_of_the_vector_env_and_the_core() -> None:
    venv = glance_rl.DriveVectorEnv(4, map="d")
    obs, info = venv.reset(seed=[1, 2, 3, 4])
    actions: npt.NDArray[np.int64] = np.zeros(4, dtype=np.int64)
    obs, rewards, terminated, truncated, info = venv.step(actions)
    assert obs.shape == (4, 7) and rewards.shape == (4,)
    poses: tuple[Any, ...] = venv.call("pose")
    assert len(poses) == 4
    core = _core.Drive({"map": "b"}, 2, True)
    o, s = core.reset([5, 6])
    assert o.shape == (2, 7) and s.shape == (2,)
    r: glance_rl.TrainResult = glance_rl.train({"episodes": 3, "eval_episodes": 1})
    assert r.q.shape == (glance_rl.N_STATES, glance_rl.N_ACTIONS)
    made = gym.make("glance/Drive-v0", episode_steps=10)
    assert made.spec is not None and made.spec.max_episode_steps == 10
