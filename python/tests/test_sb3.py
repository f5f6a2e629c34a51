"""The SB3 adapter: step for step what DummyVecEnv over single environments
with the same seeds gives, and PPO on it."""

import os

import gymnasium as gym
import numpy as np
import pytest

if os.environ.get("GLANCE_REQUIRE_SB3") != "1":
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is not installed (the sb3 extra)")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv  # noqa: E402

import glance_rl  # noqa: E402
from glance_rl.sb3 import DriveVecEnv, make_vec_env  # noqa: E402


def same_info(a, b):
    assert a.keys() == b.keys(), (a.keys(), b.keys())
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert np.array_equal(a[k], b[k]) and a[k].dtype == b[k].dtype, k
        else:
            assert a[k] == b[k] and type(a[k]) is type(b[k]), (k, a[k], b[k])


@pytest.mark.parametrize("n,kwargs", [(1, {}), (6, {"critic": "traffic", "map": "e"})])
def test_the_adapter_matches_dummy_vec_env_step_for_step(n, kwargs):
    steps = 9  # short episodes: many same-step resets
    ours = make_vec_env("glance/Drive-v0", n_envs=n, episode_steps=steps, **kwargs)
    assert isinstance(ours, VecEnv) and ours.num_envs == n
    theirs = DummyVecEnv([lambda: gym.make("glance/Drive-v0", episode_steps=steps, **kwargs)
                          for _ in range(n)])
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    ours.seed(40)
    theirs.seed(40)
    a, b = ours.reset(), theirs.reset()
    assert np.array_equal(a, b) and a.dtype == b.dtype
    for x, y in zip(ours.reset_infos, theirs.reset_infos):
        same_info(x, y)
    rng = np.random.default_rng(5)
    ended = 0
    for _ in range(4 * steps + 3):
        actions = rng.integers(0, 28, size=n)
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = theirs.step(actions)
        assert np.array_equal(o1, o2) and o1.dtype == o2.dtype
        assert np.array_equal(r1, r2) and r1.dtype == r2.dtype == np.float32
        assert np.array_equal(d1, d2) and d1.dtype == d2.dtype
        for x, y in zip(i1, i2):
            same_info(x, y)
        ended += int(d1.sum())
        for x, y in zip(ours.reset_infos, theirs.reset_infos):
            same_info(x, y)
    assert ended == 4 * n


def test_attributes_methods_and_wrappers_through_the_adapter():
    ours = make_vec_env("glance/Drive-b-rules-v0", n_envs=3, seed=1, render_mode="rgb_array")
    ours.reset()
    assert ours.get_attr("episode_steps") == [100] * 3
    assert len(ours.env_method("pose", indices=[0, 2])) == 2
    ours.set_attr("tag", 7, indices=1)
    assert ours.get_attr("tag", indices=[1]) == [7]
    assert ours.env_is_wrapped(gym.Wrapper) == [False] * 3
    assert ours.render_mode == "rgb_array" and len(ours.get_images()) == 3
    with pytest.raises(TypeError, match="adapts a glance_rl.DriveVectorEnv"):
        DriveVecEnv(gym.make_vec("glance/Drive-v0", num_envs=2, vectorization_mode="sync"))


def test_ppo_learns_on_the_native_vector_env():
    import torch

    torch.set_num_threads(1)
    env = make_vec_env("glance/Drive-v0", n_envs=16, seed=0, episode_steps=50)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=128, n_epochs=2, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32]})
    model.learn(total_timesteps=16 * 32 * 2)
    assert model.num_timesteps == 16 * 32 * 2
    obs = env.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (16,) and all(0 <= a < glance_rl.N_ACTIONS for a in actions)


def test_the_ppo_throughput_benchmark_runs(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "sb3_ppo.py"
    spec = importlib.util.spec_from_file_location("sb3_ppo", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    report = bench.main(["--num-envs", "2", "--n-steps", "8", "--rollouts", "1", "--repeats", "1",
                         "--out", str(tmp_path / "ppo.json")])
    assert all(v > 0 for v in report["results"]["2"].values()) and len(report["results"]["2"]) == 2
