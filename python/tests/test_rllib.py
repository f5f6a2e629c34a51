"""RLlib: register_env and one tiny PPO iteration on a local Ray."""

import os

import pytest

import glance_rl

if os.environ.get("GLANCE_REQUIRE_RLLIB") != "1":
    pytest.importorskip("ray.rllib", reason="RLlib is not installed (the rllib extra: ray[rllib])")


def test_register_env_refuses_other_ids():
    import glance_rl.rllib

    with pytest.raises(ValueError, match="CartPole-v1 is not a glance_rl id"):
        glance_rl.rllib.register_env("CartPole-v1")


def test_a_tiny_rllib_ppo_runs_on_a_registered_env():
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig

    import glance_rl.rllib

    name = glance_rl.rllib.register_env("glance/Drive-c-traffic-v0")
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        config = (
            PPOConfig()
            .environment(name, env_config={"episode_steps": 20})
            .env_runners(num_env_runners=0)
            .training(train_batch_size_per_learner=64, minibatch_size=32, num_epochs=1)
        )
        algo = config.build_algo()
        result = algo.train()
        algo.stop()
    finally:
        ray.shutdown()
    runners = result["env_runners"]
    assert runners["num_env_steps_sampled"] >= 64
    assert glance_rl.N_ACTIONS == 28
