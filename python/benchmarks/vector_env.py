"""Environment steps per second: glance's native vector environment against
Gymnasium's own SyncVectorEnv, measured in one run on this machine.

    python python/benchmarks/vector_env.py                     # N = 1024, ~3 s per contender
    python python/benchmarks/vector_env.py --num-envs 64 --seconds 1 --out bench.json

Contenders (random actions, drawn before timing; autoreset as each declares):
  glance-native   gym.make_vec("glance/Drive-v0", vectorization_mode="vector_entry_point")
  glance-sync     SyncVectorEnv over N single glance/Drive-v0 environments
  frozenlake-sync SyncVectorEnv over N FrozenLake-v1 (the usual Python baseline)

Each is stepped in rounds until `--seconds` have passed; the figure is the
median over `--repeats` rounds of N × steps / elapsed. Prints a table and
writes the figures as JSON (`--out`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import gymnasium as gym
import numpy as np

import glance_rl  # noqa: F401  (registers the environments)


def contenders(n: int):
    yield "glance-native", lambda: gym.make_vec(
        "glance/Drive-v0", num_envs=n, vectorization_mode="vector_entry_point")
    yield "glance-sync", lambda: gym.make_vec("glance/Drive-v0", num_envs=n, vectorization_mode="sync")
    yield "frozenlake-sync", lambda: gym.make_vec("FrozenLake-v1", num_envs=n, vectorization_mode="sync")


def measure(make, n: int, seconds: float, repeats: int, seed: int) -> list[float]:
    env = make()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, env.single_action_space.n, size=(256, n))
    rates = []
    for _ in range(repeats):
        steps = 0
        start = time.perf_counter()
        while True:
            for a in actions:
                env.step(a)
            steps += len(actions)
            elapsed = time.perf_counter() - start
            if elapsed >= seconds / repeats:
                break
        rates.append(n * steps / elapsed)
    env.close()
    return rates


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--seconds", type=float, default=3.0, help="time per contender")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--skip", nargs="*", default=[], help="contenders to leave out")
    p.add_argument("--out", help="write the figures here as JSON")
    args = p.parse_args(argv)
    if args.num_envs < 1 or args.seconds <= 0 or args.repeats < 1:
        p.error("--num-envs, --seconds and --repeats must be positive")
    results = {}
    for name, make in contenders(args.num_envs):
        if name in args.skip:
            continue
        rates = measure(make, args.num_envs, args.seconds, args.repeats, args.seed)
        results[name] = {"median_steps_per_s": statistics.median(rates), "rounds": rates}
        print(f"{name:16} {statistics.median(rates):>14,.0f} steps/s  (N = {args.num_envs})", flush=True)
    if "glance-native" in results and "frozenlake-sync" in results:
        ratio = results["glance-native"]["median_steps_per_s"] / results["frozenlake-sync"]["median_steps_per_s"]
        print(f"glance-native / frozenlake-sync: {ratio:,.0f}×")
    report = {
        "num_envs": args.num_envs,
        "seconds": args.seconds,
        "repeats": args.repeats,
        "load_average": os.getloadavg(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "gymnasium": gym.__version__,
        "results": results,
    }
    if args.out:
        with open(args.out, "w") as f:
            json.dump(report, f, indent=2)
        print(f"wrote {args.out}")
    return report


if __name__ == "__main__":
    main()
