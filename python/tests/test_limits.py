"""Counts given from Python are bounded in Rust before anything is allocated
(issue 11, docs/limits.md): too large is a ValueError naming the key and the limit."""

import numpy as np
import pytest

import glance_rl as glance


def test_episodes_are_bounded():
    with pytest.raises(ValueError, match=r"episodes = 1099511627776: more than the 10000000"):
        glance.train({"episodes": 2**40, "episode_steps": 1})


def test_num_envs_and_fixations_are_bounded():
    with pytest.raises(ValueError, match=r"num_envs = 1000000: more than the 65536"):
        glance.DriveVectorEnv(num_envs=1_000_000)
    with pytest.raises(ValueError, match=r"fixations = 100000000: more than the 10000"):
        glance.saliency(np.zeros((64, 64, 3), np.uint8), fixations=100_000_000)
