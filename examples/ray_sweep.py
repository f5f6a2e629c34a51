"""A sweep over configurations × seeds with Ray Tune, each trial one
``glance_rl.train`` run: the same script on a laptop and on a Ray cluster.

    python examples/ray_sweep.py                          # local Ray, all cores
    python examples/ray_sweep.py --address auto           # on a running Ray cluster
    python examples/ray_sweep.py --episodes 200 --seeds 3 --out sweep.csv

The grid (``--alpha``, ``--critic``) × ``--seeds`` seeds is the cross product,
as ``glance sweep`` makes it. Every trial's result (final reward: mean reward
per step over the last tenth of the episodes; the greedy evaluation; the Table 2
rows matched) becomes one row of ``--out`` (CSV), sorted by configuration and
seed, so the file is the same whichever machine ran which trial.
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from typing import Any

import numpy as np
import ray
from ray import tune

import glance_rl

COLUMNS = ["critic", "alpha", "seed", "final_reward", "eval_reward", "eval_red_lights",
           "rules_matched"]


def trial(config: dict[str, Any]) -> dict[str, Any]:
    """One Ray Tune trial: a whole training run in Rust (the GIL is released)."""
    result = glance_rl.train(config)
    avg = result.episodes["avg_reward"]
    tail = avg[len(avg) - max(1, len(avg) // 10):]
    return {
        "final_reward": float(np.mean(tail)),
        "eval_reward": result.evaluation["avg_reward"],
        "eval_red_lights": result.evaluation["red_lights"],
        "rules_matched": int(sum(result.table2["matched"])),
    }


def sweep(alphas: list[float], critics: list[str], seeds: int, episodes: int,
          first_seed: int = 1) -> list[dict[str, Any]]:
    """Run the grid on the Ray instance this process is connected to; one row per trial."""
    space = {
        "alpha": tune.grid_search(alphas),
        "critic": tune.grid_search(critics),
        "seed": tune.grid_search(list(range(first_seed, first_seed + seeds))),
        "episodes": episodes,
    }
    # One CPU per trial: a run is single-threaded Rust.
    trainable = tune.with_resources(trial, {"cpu": 1})
    # Ray Tune's own bookkeeping goes to a temporary folder; the rows are the result.
    with tempfile.TemporaryDirectory(prefix="glance-ray-") as storage:
        results = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(reuse_actors=False),
            run_config=tune.RunConfig(storage_path=storage, name="glance", verbose=0),
        ).fit()
    rows = []
    for r in results:
        if r.error:
            raise RuntimeError(f"a trial failed: {r.error}")
        rows.append({**{k: r.config[k] for k in ("critic", "alpha", "seed")},
                     **{k: r.metrics[k] for k in COLUMNS[3:]}})
    rows.sort(key=lambda row: (row["critic"], row["alpha"], row["seed"]))
    return rows


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--address", help="a Ray cluster to join (e.g. auto); default: start a local one")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance [default: all]")
    p.add_argument("--alpha", type=float, nargs="+", default=[0.1, 0.3])
    p.add_argument("--critic", nargs="+", default=["rules", "traffic"])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--seed", type=int, default=1, help="the first seed")
    p.add_argument("--episodes", type=int, default=2000)
    p.add_argument("--out", default="ray-sweep.csv", help="CSV of one row per trial")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.episodes < 1:
        p.error("--seeds and --episodes must be at least 1")
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=args.address, num_cpus=args.num_cpus, include_dashboard=False,
                 log_to_driver=False)
    try:
        rows = sweep(args.alpha, args.critic, args.seeds, args.episodes, args.seed)
    finally:
        if started_here:
            ray.shutdown()
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    for row in rows:
        print(", ".join(f"{k} {row[k]}" for k in COLUMNS))
    print(f"wrote {args.out} ({len(rows)} trials)")
    return rows


if __name__ == "__main__":
    main()
    sys.exit(0)
