"""SB3 PPO's collection throughput: the native vector environment through
glance_rl.sb3.DriveVecEnv against DummyVecEnv over single environments, in
one run, with the same network and settings.

    python python/benchmarks/sb3_ppo.py                       # N = 8 and 64
    python python/benchmarks/sb3_ppo.py --num-envs 16 --rollouts 4 --out ppo.json

For each N and contender, PPO (MlpPolicy, 64-64, n_steps = 128, one thread,
on the CPU) learns for `--rollouts` rollouts; the figure is env steps per
second of rollout collection alone (PPO.collect_rollouts: policy forward
passes and environment steps, not the gradient updates), the median over
`--repeats` runs. Prints a table and writes JSON (`--out`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

import glance_rl  # noqa: F401  (registers the environments)
from glance_rl.sb3 import make_vec_env


class TimedPPO(PPO):
    """PPO that times its rollout collection."""

    collect_seconds = 0.0
    collected = 0

    def collect_rollouts(self, env: VecEnv, callback: Any, rollout_buffer: Any,
                         n_rollout_steps: int) -> bool:
        start = time.perf_counter()
        ok = super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        self.collect_seconds += time.perf_counter() - start
        self.collected += n_rollout_steps * env.num_envs
        return bool(ok)


def contenders(n: int) -> dict[str, Any]:
    return {
        "glance-native (DriveVecEnv)": lambda: make_vec_env("glance/Drive-v0", n_envs=n, seed=0),
        "DummyVecEnv of Drive-v0": lambda: DummyVecEnv(
            [lambda: gym.make("glance/Drive-v0") for _ in range(n)]),
    }


def measure(make: Any, n: int, n_steps: int, rollouts: int) -> float:
    env = make()
    env.seed(0)
    model = TimedPPO("MlpPolicy", env, n_steps=n_steps, batch_size=min(256, n * n_steps),
                     n_epochs=1, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    model.learn(total_timesteps=n * n_steps * rollouts)
    env.close()
    return model.collected / model.collect_seconds


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--num-envs", type=int, nargs="+", default=[8, 64])
    p.add_argument("--n-steps", type=int, default=128)
    p.add_argument("--rollouts", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    results: dict[str, dict[str, float]] = {}
    for n in args.num_envs:
        for name, make in contenders(n).items():
            runs = [measure(make, n, args.n_steps, args.rollouts) for _ in range(args.repeats)]
            results.setdefault(str(n), {})[name] = statistics.median(runs)
    print(f"SB3 PPO rollout collection, env steps/s (median of {args.repeats}; "
          f"load {os.getloadavg()[0]:.1f} at the end)")
    print("| N | " + " | ".join(next(iter(results.values()))) + " | ratio |")
    print("|---|---|---|---|")
    for n, r in results.items():
        a, b = r.values()
        print(f"| {n} | {a:,.0f} | {b:,.0f} | {a / b:.1f}× |")
    report = {"results": results, "n_steps": args.n_steps, "rollouts": args.rollouts,
              "machine": platform.platform(), "load_average": os.getloadavg()}
    if args.out:
        with open(args.out, "w") as f:
            json.dump(report, f, indent=2)
    return report


if __name__ == "__main__":
    main()
