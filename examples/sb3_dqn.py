"""Stable-Baselines3's DQN on glance/Drive-v0: a neural Q-function instead of
the paper's table, on the same augmented actions.

    pip install "./python[sb3]"                 # Stable-Baselines3 and PyTorch
    python examples/sb3_dqn.py                  # map c, rule critic, 200k steps
    python examples/sb3_dqn.py --timesteps 50000 --critic traffic --seed 2

SB3 one-hot encodes the MultiDiscrete observation (the seven digits). After
learning, the script evaluates the greedy policy for `--eval-episodes`
episodes (average reward per step, red lights) and reads Table 2 out of the
network: the greedy action in each Table 2 state. Writes nothing; prints a
table. Not run in CI (PyTorch is large); the README reports what one run reached.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN

import glance_rl

TABLE2 = {"0001019": ("F", "FR"), "1010002": ("N", "FR"), "1010003": ("F", "N"),
          "1011019": ("F", "N")}


def observation(code: str) -> np.ndarray:
    """The environment's observation of a seven-digit state."""
    return np.array([int(d) for d in code[:6]] + ["923".index(code[6])], dtype=np.int64)


def main(argv: list[str] | None = None) -> tuple[int, float, int]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--map", default="c")
    p.add_argument("--critic", default="rules", choices=["rules", "traffic"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--eval-episodes", type=int, default=100)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    env = gym.make("glance/Drive-v0", map=args.map, critic=args.critic)
    model = DQN(
        "MlpPolicy",
        env,
        gamma=0.9,  # the paper's discount
        learning_rate=1e-3,
        buffer_size=50_000,
        learning_starts=1_000,
        batch_size=64,
        train_freq=4,
        target_update_interval=1_000,
        exploration_fraction=0.5,
        exploration_final_eps=0.02,
        policy_kwargs={"net_arch": [64, 64]},
        seed=args.seed,
        verbose=0,
    )
    model.learn(total_timesteps=args.timesteps, progress_bar=False)

    # Greedy evaluation on its own seeds.
    rewards: list[float] = []
    red = 0
    for ep in range(args.eval_episodes):
        obs, _ = env.reset(seed=10_000 + ep)
        total, done = 0.0, False
        steps = 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, info = env.step(int(action))
            total += float(r)
            steps += 1
            red += info["red_light"]
            done = term or trunc
        rewards.append(total / steps)
    print(f"DQN, {args.timesteps} steps, map {args.map}, {args.critic} critic, seed {args.seed}")
    print(f"greedy evaluation: {np.mean(rewards):.3f} reward per step, {red} red lights "
          f"in {args.eval_episodes} episodes")
    print("| state | Table 2 | DQN | matched |\n|---|---|---|---|")
    matched = 0
    for code, expected in TABLE2.items():
        action, _ = model.predict(observation(code), deterministic=True)
        learned = glance_rl.decode_action(int(action))
        matched += learned == expected
        print(f"| {code} | {'+'.join(expected)} | {'+'.join(learned)} | "
              f"{'yes' if learned == expected else 'no'} |")
    print(f"{matched} of 4 Table 2 rows")
    return matched, float(np.mean(rewards)), red


if __name__ == "__main__":
    main()
