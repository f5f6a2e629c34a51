"""A tabular Q-learner in plain Python against glance/Drive-v0 (the paper's
experiment, docs/model.md), that recovers Table 2.

    python examples/q_learning.py                 # map c, rule critic, 2000 episodes
    python examples/q_learning.py --episodes 300 --critic traffic --seed 4

Q(s, a) ← (1 − α) Q(s, a) + α (r + γ max_a' Q(s', a')), ε-greedy with ε falling
linearly from 1.0 to 0.02 over the first 80% of the episodes, ties broken at
random while learning and toward the lowest action index when reading the
rules out. Prints the greedy rule of each Table 2 state and exits with status 1
if a row is not recovered.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import glance_rl

# Table 2 in glance's encoding (docs/model.md, "Critics"): state → (motor, attention).
TABLE2 = {
    "0001019": ("F", "FR"),  # rule 1: two cells before a cross
    "1010002": ("N", "FR"),  # rule 2: one cell before a cross, red
    "1010003": ("F", "N"),  # rule 3: one cell before a cross, green
    "1011019": ("F", "N"),  # rules 4–5: in the cross, and on straight roads
}


def learn(
    episodes: int,
    seed: int,
    map_name: str = "c",
    critic: str = "rules",
    alpha: float = 0.3,
    gamma: float = 0.9,
) -> np.ndarray:
    """Learn for `episodes` episodes; returns the Q-table (192 × 28)."""
    env = gym.make("glance/Drive-v0", map=map_name, critic=critic)
    rng = np.random.default_rng(seed)
    q = np.zeros((glance_rl.N_STATES, glance_rl.N_ACTIONS))
    decay = max(1, int(0.8 * episodes))
    _, info = env.reset(seed=seed)
    for episode in range(episodes):
        epsilon = max(0.02, 1.0 - (1.0 - 0.02) * episode / decay)
        if episode > 0:
            _, info = env.reset()
        s = info["state_index"]
        truncated = False
        while not truncated:
            if rng.random() < epsilon:
                a = int(rng.integers(glance_rl.N_ACTIONS))
            else:
                row = q[s]
                a = int(rng.choice(np.flatnonzero(row == row.max())))
            _, r, _, truncated, info = env.step(a)
            s2 = info["state_index"]
            # The time limit is not a terminal state: always bootstrap.
            q[s, a] += alpha * (r + gamma * q[s2].max() - q[s, a])
            s = s2
    return q


def table2_rows(q: np.ndarray) -> list[dict[str, Any]]:
    """The greedy rule of each Table 2 state (lowest index on ties) against the paper's."""
    rows = []
    for code, expected in TABLE2.items():
        learned = glance_rl.decode_action(int(np.argmax(q[glance_rl.state_index(code)])))
        rows.append({"state": code, "expected": expected, "learned": learned,
                     "matched": learned == expected})
    return rows


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=2000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--map", default="c")
    p.add_argument("--critic", default="rules", choices=["rules", "traffic"])
    args = p.parse_args(argv)
    q = learn(args.episodes, args.seed, args.map, args.critic)
    rows = table2_rows(q)
    print("| state | Table 2 | learned | matched |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['state']} | {'+'.join(r['expected'])} | {'+'.join(r['learned'])} | "
              f"{'yes' if r['matched'] else 'no'} |")
    return rows


if __name__ == "__main__":
    sys.exit(0 if all(r["matched"] for r in main()) else 1)
