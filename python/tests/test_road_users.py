"""Worlds with road users (map e, or cars on any map): the observation is the
road-user state the command line learns (the six occupancy integers, the
attended locations and what is on each), the action space is the sight's,
the rule critic pays rules/road-users.toml, copies continue identically with
the cars and pedestrians, and the vector environment's rows are single
environments."""

import copy
import csv
import json
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import glance_rl

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
LOCATIONS = ["FL", "FF", "FR", "L", "F", "R"]
#: `glance_core::setup::stream`: seed s's stream k starts from s ^ (k × this).
STREAM_MIX = 0x9E37_79B9_7F4A_7C15
STREAM_WORLD, STREAM_EVAL = 1, 3


def seed_of_stream(seed, stream):
    """The seed whose world stream (what ``reset(seed=...)`` restarts) is
    ``seed``'s stream ``stream`` in a run of the command line."""
    mix = lambda k: (k * STREAM_MIX) % 2**64  # noqa: E731
    return seed ^ mix(stream) ^ mix(STREAM_WORLD)


def glance_command():
    exe = Path(sys.executable).parent / "glance"
    if not exe.exists():
        if os.environ.get("GLANCE_REQUIRE_CLI") == "1":
            pytest.fail(f"no glance command in {exe.parent}: install ./python-cli (the cli extra)")
        pytest.skip("the glance command is not installed (pip install ./python-cli \"./python[cli]\")")
    return str(exe)


def attended(env, action):
    """The cells an action of `env` attends, by its name (`F+FL+R`: FL and R)."""
    name = env.unwrapped.action_name(action)
    return [c for c in name.split("+")[1:] if c != "N"]


def test_map_e_observes_the_road_user_state_of_its_sight():
    env = gym.make("glance/Drive-e-traffic-v0")
    assert env.unwrapped.road_users
    assert env.action_space == gym.spaces.Discrete(28)
    assert env.observation_space == gym.spaces.MultiDiscrete([2] * 6 + [7, 5], dtype=np.int64)
    two = glance_rl.DriveEnv(map="e", critic="traffic", attention_cells=2)
    assert two.action_space.n == 4 * 22
    assert list(two.observation_space.nvec) == [2] * 6 + [7, 5, 7, 5]
    oracle = glance_rl.DriveEnv(map="e", critic="traffic", attention="oracle")
    assert oracle.action_space.n == 4
    assert list(oracle.observation_space.nvec) == [2] * 6 + [5] * 6
    # The paper's maps keep the paper's seven digits and 28 actions.
    paper = glance_rl.DriveEnv(map="c")
    assert not paper.road_users
    assert list(paper.observation_space.nvec) == glance_rl.envs.OBSERVATION_NVEC


@pytest.mark.parametrize("keys", [{}, {"attention_cells": 2}, {"attention_cells": 3},
                                  {"attention": "oracle"}])
def test_the_observation_is_the_state_the_command_line_prints(keys):
    # Decoded in Python from the documented space, every observation is the
    # printed state (the command line's form, as in rules files and
    # qtable.json), its index that of glance train's Q-table, the attended
    # locations those the previous action chose, and a content is a light
    # only on a building and a car or pedestrian only on a road.
    env = glance_rl.DriveEnv(map="e", critic="traffic", episode_steps=150, **keys)
    oracle = keys.get("attention") == "oracle"
    rng = np.random.default_rng(7)
    obs, info = env.reset(seed=3)
    assert obs in env.observation_space
    if not oracle:
        assert all(loc == 6 for loc in obs[6::2]), obs  # nothing attended yet
    seen = set()
    for t in range(600):
        action = int(rng.integers(env.action_space.n))
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs in env.observation_space
        code = glance_rl.observation_code(obs, oracle=oracle)
        assert code == info["state"], (t, obs, info)
        assert env.state_index(code) == info["state_index"]
        occupancy = obs[:6]
        if oracle:
            pairs = list(zip(range(6), obs[6:]))
        else:
            pairs = [(int(loc), int(c)) for loc, c in zip(obs[6::2], obs[7::2]) if loc != 6]
            assert [LOCATIONS[loc] for loc, _ in pairs] == attended(env, action), (t, action)
            assert all(c == 0 for loc, c in zip(obs[6::2], obs[7::2]) if loc == 6)
        for loc, c in pairs:
            allowed = {0, 1, 2} if occupancy[loc] == 1 else {0, 3, 4}
            assert c in allowed, (t, obs)
            seen.add(int(c))
        if truncated:
            env.reset()
    # Lights and cars are both seen on map e.
    assert {1, 2} & seen and 3 in seen, seen


@pytest.mark.parametrize("critic", ["traffic", "rules"])
def test_the_command_lines_evaluation_on_map_e_replays_in_the_environment(critic, tmp_path):
    # glance train on map e writes qtable.json (the greedy action of every
    # state it visited, by its printed state) and evaluation.csv (the greedy
    # evaluation on the evaluation stream). The same greedy policy played in
    # DriveEnv on that stream, looked up by info["state"] (action 0, the
    # lowest index, in a state the run never visited), gives the same
    # episodes: the same rewards, off-road moves, red lights and collisions.
    # A state printed or observed otherwise than the command line does, or
    # other road-user dynamics, would take other actions and part ways.
    seed, episodes, steps = 6, 8, 80
    run = tmp_path / "run"
    subprocess.run([glance_command(), "train", "--map", "e", "--critic", critic,
                    "--episodes", "60", "--steps", str(steps), "--seed", str(seed),
                    "--set", f"eval_episodes={episodes}", "--out", str(run), "-q"],
                   check=True, capture_output=True, text=True)
    table = json.loads((run / "qtable.json").read_text())
    assert table["state_format"] == "road-users" and table["sight"] == "k=1"
    policy = {state: row["greedy"] for state, row in table["states"].items()}
    with open(run / "evaluation.csv", newline="") as f:
        (cli,) = list(csv.DictReader(f))
    env = glance_rl.DriveEnv(map="e", critic=critic, episode_steps=steps)
    totals = {"reward": 0.0, "off_road": 0, "red_lights": 0, "signal_entries": 0,
              "collisions": 0}
    looked_up = 0
    for episode in range(episodes):
        obs, info = env.reset(seed=seed_of_stream(seed, STREAM_EVAL) if episode == 0 else None)
        for _ in range(steps):
            assert glance_rl.observation_code(obs) == info["state"]
            name = policy.get(info["state"])
            looked_up += name is not None
            action = env.action_index(name) if name else 0
            obs, reward, _, truncated, info = env.step(action)
            totals["reward"] += reward
            totals["off_road"] += info["off_road"]
            totals["red_lights"] += info["red_light"]
            totals["signal_entries"] += info["signal_entry"]
            totals["collisions"] += info["collision"]
        assert truncated
    assert looked_up > episodes * steps // 2  # the run's states are the environment's
    assert int(cli["episodes"]) == episodes
    for key in ["off_road", "red_lights", "signal_entries", "collisions"]:
        assert totals[key] == int(cli[key]), (key, totals, cli)
    assert totals["reward"] / (episodes * steps) == pytest.approx(float(cli["avg_reward"]))


def test_the_rule_critic_pays_rules_road_users_toml_on_map_e():
    rules = tomllib.loads((ROOT / "rules" / "road-users.toml").read_text())["rule"]
    by_state = {r["state"]: r for r in rules}
    env = gym.make("glance/Drive-e-rules-v0", episode_steps=200)
    u = env.unwrapped
    config = u.config
    assert config["critic"] == "rules" and config["map"] == "e"
    rng = np.random.default_rng(11)
    obs, info = env.reset(seed=2)
    paid = {"rule": 0, "wrong": 0, "default": 0, "collision": 0}
    for _ in range(3000):
        rule = by_state.get(info["state"])
        if rule is not None and rng.random() < 0.6:
            action = u.action_index(f"{rule['action']}+{rule['attention']}")
        else:
            action = int(rng.integers(28))
        state = info["state"]
        obs, reward, terminated, truncated, info = env.step(action)
        if info["collision"]:
            expected, kind = config["collision_reward"], "collision"
        elif info["off_road"]:
            expected, kind = config["off_road_reward"], None
        elif state in by_state:
            r = by_state[state]
            if u.action_name(action) == f"{r['action']}+{r['attention']}":
                expected, kind = float(r["reward"]), "rule"
            else:
                expected, kind = config["wrong_rule_reward"], "wrong"
        else:
            expected, kind = config["default_reward"], "default"
        assert reward == expected, (state, u.action_name(action), info)
        if kind:
            paid[kind] += 1
        if truncated:
            obs, info = env.reset()
    assert all(n > 0 for n in paid.values()), paid


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("keys", [{}, {"attention_cells": 2}])
def test_a_copy_mid_episode_with_cars_continues_identically(how, keys):
    env = glance_rl.DriveEnv(map="e", critic="traffic", episode_steps=60, **keys)
    rng = np.random.default_rng(5)
    env.reset(seed=9)
    for _ in range(37):
        env.step(int(rng.integers(env.action_space.n)))
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert twin.render_mode == env.render_mode and twin.observation_space == env.observation_space
    collisions = 0
    for _ in range(400):  # across several episode ends, the streams going on
        a = int(rng.integers(env.action_space.n))
        one, two = env.step(a), twin.step(a)
        assert np.array_equal(one[0], two[0]) and one[1:4] == two[1:4] and one[4] == two[4]
        collisions += one[4]["collision"]
        if one[3]:
            assert np.array_equal(env.reset()[0], twin.reset()[0])
    assert collisions > 0


def test_the_vector_environments_rows_are_single_environments_on_map_e():
    n, steps = 3, 140
    vec = gym.make_vec("glance/Drive-e-traffic-v0", num_envs=n, episode_steps=50,
                       vectorization_mode="vector_entry_point", attention_cells=2)
    assert vec.single_observation_space == gym.spaces.MultiDiscrete(
        [2] * 6 + [7, 5, 7, 5], dtype=np.int64)
    assert vec.single_action_space == gym.spaces.Discrete(88)
    singles = [glance_rl.DriveEnv(map="e", critic="traffic", episode_steps=50,
                                  attention_cells=2) for _ in range(n)]
    obs, info = vec.reset(seed=4)
    for i, e in enumerate(singles):
        o, inf = e.reset(seed=4 + i)
        assert np.array_equal(obs[i], o) and info["state_index"][i] == inf["state_index"]
    rng = np.random.default_rng(3)
    pending = [False] * n
    collisions = 0
    for _ in range(steps):
        actions = rng.integers(88, size=n)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, e in enumerate(singles):
            if pending[i]:  # next-step autoreset: the vector env reset this one
                o, inf = e.reset()
                r, c, tr = 0.0, False, False
            else:
                o, r, _, tr, inf = e.step(int(actions[i]))
                c = inf["collision"]
            assert np.array_equal(obs[i], o), i
            assert reward[i] == r and info["collision"][i] == c and truncated[i] == tr
            collisions += c
            pending[i] = tr
    assert collisions > 0


@pytest.mark.parametrize("keys", [{"attention_cells": 0}, {"attention_cells": 3},
                                  {"attention": "oracle"}, {"cars": 6, "map": "c"}])
def test_every_sight_passes_the_checker_with_warnings_as_errors(keys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = glance_rl.DriveEnv(**{"map": "e", "critic": "traffic", **keys})
        check_env(env, skip_render_check=True)
        vec = glance_rl.DriveVectorEnv(num_envs=2, **{"map": "e", "critic": "traffic", **keys})
        obs, _ = vec.reset(seed=1)
        assert obs in vec.observation_space
        obs = vec.step(vec.action_space.sample())[0]
        assert obs in vec.observation_space


def test_bad_actions_and_states_name_the_sight():
    env = glance_rl.DriveEnv(map="e", critic="traffic", attention_cells=2)
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"action 88 is not an action: actions are 0 to 87 \(motor × 22 \+ attention set\)"):
        env.step(88)
    with pytest.raises(ValueError, match="is not a state of glance/Drive-v0"):
        env.unwrapped.state_index("1010002")
    with pytest.raises(ValueError, match="is not an action of glance/Drive-v0"):
        env.unwrapped.action_index("F+Q")


def test_train_on_map_e_learns_over_the_environments_states_and_its_evaluation_replays():
    # glance_rl.train on map e: the Q-table's rows are DriveEnv's state
    # indices (the states named alike), and the greedy policy of that table
    # (lowest index on ties) played in DriveEnv on the evaluation stream
    # gives the run's own evaluation, collisions included.
    seed, episodes, steps = 8, 5, 60
    r = glance_rl.train({"map": "e", "critic": "traffic", "episodes": 80, "episode_steps": steps,
                         "eval_episodes": episodes, "seed": seed})
    env = glance_rl.DriveEnv(map="e", critic="traffic", episode_steps=steps)
    assert r.q.shape == (env.unwrapped._core.n_states, env.action_space.n) == (1216, 28)
    assert [env.state_code(i) for i in range(0, 1216, 97)] == r.states[::97]
    assert r.actions == [env.action_name(a) for a in range(28)]
    assert len(r.episodes["collisions"]) == 80 and r.episodes["collisions"].sum() > 0
    totals = {"off_road": 0, "red_lights": 0, "signal_entries": 0, "collisions": 0}
    reward = 0.0
    for episode in range(episodes):
        _, info = env.reset(seed=seed_of_stream(seed, STREAM_EVAL) if episode == 0 else None)
        for _ in range(steps):
            a = int(np.argmax(r.q[info["state_index"]]))
            _, rew, _, _, info = env.step(a)
            reward += rew
            totals["off_road"] += info["off_road"]
            totals["red_lights"] += info["red_light"]
            totals["signal_entries"] += info["signal_entry"]
            totals["collisions"] += info["collision"]
    assert r.evaluation["episodes"] == episodes
    assert {k: r.evaluation[k] for k in totals} == totals
    assert reward / (episodes * steps) == pytest.approx(r.evaluation["avg_reward"])


def test_train_on_map_e_with_the_rule_critic_reads_out_the_road_user_rules():
    r = glance_rl.train({"map": "e", "critic": "rules", "episodes": 150, "eval_episodes": 2,
                         "seed": 4})
    rules = tomllib.loads((ROOT / "rules" / "road-users.toml").read_text())["rule"]
    assert list(r.table2["rule"]) == [x["label"] for x in rules]
    assert list(r.table2["state"]) == [x["state"] for x in rules]
    assert list(r.table2["expected"]) == [f"{x['action']}+{x['attention']}" for x in rules]
    # A matched row is the greedy action of its state in the Q-table.
    for state, expected, matched in zip(r.table2["state"], r.table2["expected"],
                                        r.table2["matched"]):
        greedy = r.actions[int(np.argmax(r.q[r.states.index(state)]))]
        assert matched == (greedy == expected), (state, greedy, expected)
    assert any(r.table2["matched"])
    # The rule table names states and actions as the command line does.
    assert all("@" in s or s.endswith("9") for s in r.rules["state"])
    assert set(r.rules["table2_rule"]) - {""} <= {x["label"] for x in rules}


def test_the_text_rendering_draws_the_cars_and_every_attended_cell():
    import re

    env = glance_rl.DriveEnv(map="e", critic="traffic", render_mode="ansi", attention_cells=2)
    env.reset(seed=1)
    env.step(env.action_index("F+F+FR"))
    text = env.render()
    grid = re.sub(r"\x1b\[[0-9;]*m", "", text).splitlines()[:-1]
    # Map e's 8 cars (two may share a cell, one per lane); no car letters on a paper map.
    assert 1 <= sum(line.count("c") for line in grid) <= 8
    assert text.count("\x1b[30;43m") == 2  # both attended cells on yellow
    paper = glance_rl.DriveEnv(map="c", render_mode="ansi")
    paper.reset(seed=1)
    assert not any("c" in line for line in paper.render().splitlines()[:-1])


# --- the visual environment on a world with road users ---------------------------------------

#: Scenes the visual environment's classifiers train on in these tests (the
#: default is 1500; fewer keep the tests quick, and the agreement below is
#: measured with these).
VISUAL_TRAIN = 300


def visual_and_symbolic_traces(seed, steps, keys=None):
    """DriveVisualEnv and DriveEnv on map e, the same seed and the same
    actions (motor forward most of the time, the attention random): per
    step the two printed states, the two poses, and both collision flags."""
    keys = {"map": "e", "critic": "traffic", "episode_steps": 100, **(keys or {})}
    visual = glance_rl.DriveVisualEnv(train_images=VISUAL_TRAIN, **keys)
    symbolic = glance_rl.DriveEnv(**keys)
    rng = np.random.default_rng(seed)
    _, vi = visual.reset(seed=seed)
    _, si = symbolic.reset(seed=seed)
    out = [(vi["state"], si["state"], visual.pose(), symbolic.pose(), False, False)]
    for _ in range(steps):
        motor = "F" if rng.random() < 0.6 else ["N", "TL", "TR"][int(rng.integers(3))]
        action = glance_rl.encode_action(motor, LOCATIONS[int(rng.integers(6))]
                                         if rng.random() < 0.9 else "N")
        _, vr, _, vt, vi = visual.step(action)
        _, sr, _, st, si = symbolic.step(action)
        assert vt == st
        out.append((vi["state"], si["state"], visual.pose(), symbolic.pose(),
                    vi["collision"], si["collision"]))
        if vt:
            _, vi = visual.reset()
            _, si = symbolic.reset()
    return visual, out


def test_the_visual_environment_on_map_e_perceives_the_symbolic_road_user_state():
    # The same world (the same seed, the same actions: the world's stream
    # does not depend on the perception), seen through pixels: the poses and
    # collisions are the symbolic environment's on every step, and the
    # road-user state read from the frame (occupancy per tile, the attended
    # tile, car / pedestrian / light recognised there) is DriveEnv's on at
    # least 95% of the steps. The cars and pedestrians are seen, not only
    # the empty road.
    visual, trace = visual_and_symbolic_traces(seed=5, steps=800)
    assert visual.road_users and visual.action_space == gym.spaces.Discrete(28)
    assert all(vp == sp for _, _, vp, sp, _, _ in trace)
    assert all(vc == sc for *_, vc, sc in trace)
    agree = sum(v == s for v, s, *_ in trace) / len(trace)
    print(f"visual = symbolic road-user state on {agree:.2%} of {len(trace)} steps")
    assert agree >= 0.95, agree
    seen = [s for v, s, *_ in trace if v == s]
    assert sum("4@" in s for s in seen) >= 10, "no car recognised"
    assert any("5@" in s for s in seen), "no pedestrian recognised"
    assert any("2@" in s or "3@" in s for s in seen), "no light recognised"
    for v, _, *_ in trace:
        assert visual.state_code(visual.state_index(v)) == v


def test_the_visual_environment_reports_collisions_and_pays_collision_reward():
    # A collision is the world's outcome, whatever the recogniser reads
    # (the fewest training scenes do).
    env = glance_rl.DriveVisualEnv(map="e", critic="traffic", train_images=20,
                                   collision_reward=-7.0, episode_steps=400)
    env.reset(seed=3)
    forward = glance_rl.encode_action("F", "N")
    rng = np.random.default_rng(0)
    collisions = 0
    for _ in range(300):
        action = forward if rng.random() < 0.7 else int(rng.integers(28))
        _, reward, _, truncated, info = env.step(action)
        if info["collision"]:
            collisions += 1
            assert reward == -7.0
        if truncated:
            env.reset()
    assert collisions > 0
    # The paper's maps report no collision key.
    paper = glance_rl.DriveVisualEnv(map="c", train_images=20)
    paper.reset(seed=1)
    assert "collision" not in paper.step(forward)[4]


def test_the_visual_environment_renders_the_cars_as_drive_env_does():
    keys = {"map": "e", "critic": "traffic"}
    visual = glance_rl.DriveVisualEnv(render_mode="rgb_array", train_images=60, **keys)
    symbolic = glance_rl.DriveEnv(render_mode="rgb_array", **keys)
    visual.reset(seed=2)
    symbolic.reset(seed=2)
    first = visual.render()
    for a in np.random.default_rng(1).integers(0, 28, size=12):
        visual.step(int(a))
        symbolic.step(int(a))
    frame = visual.render()
    assert frame.shape == first.shape and not np.array_equal(frame, first)  # the cars moved
    assert np.array_equal(frame, symbolic.render())
    # The text: the map with the cars (c) and pedestrians (p) as DriveEnv
    # draws it, then the perceived state.
    text = glance_rl.DriveVisualEnv(render_mode="ansi", train_images=60, **keys)
    symbolic = glance_rl.DriveEnv(render_mode="ansi", **keys)
    text.reset(seed=2)
    symbolic.reset(seed=2)
    for a in np.random.default_rng(1).integers(0, 28, size=12):
        _, _, _, _, info = text.step(int(a))
        symbolic.step(int(a))
    drawn, expected = text.render().splitlines(), symbolic.render().splitlines()
    assert drawn[:-1] == expected[:-1] and sum(line.count("c") for line in drawn[:-1]) >= 1
    assert f"perceived state {info['state']}" in drawn[-1]
    # Both map-e ids pass the checker with rendering, warnings as errors.
    for name in ["glance/DriveVisual-e-traffic-v0", "glance/DriveVisual-e-rules-v0"]:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(gym.make(name, render_mode="rgb_array", train_images=60).unwrapped)
