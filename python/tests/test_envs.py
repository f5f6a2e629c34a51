"""The Gymnasium environments: the checker on every registered id, with
warnings as errors, determinism, the vector environment against single ones,
rendering, the spec's episode length, configuration dicts."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import glance_rl

PRESETS = [m["name"] for m in glance_rl.maps()]
# A small recogniser training set keeps the visual environment quick to build.
VISUAL = {"train_images": 60}


def test_the_presets_are_the_papers_four_maps_and_the_city():
    assert PRESETS == ["a", "b", "c", "d", "e"]


def test_one_id_per_map_and_critic_is_registered_with_its_preset():
    ids = glance_rl.registry_ids()
    assert ids[:2] == ["glance/Drive-v0", "glance/DriveVisual-v0"]
    # Map e has road users: its ids of both kinds and both critics observe
    # the road-user state (the visual world renders the cars and pedestrians).
    expected = [f"glance/{kind}-{m}-{c}-v0" for kind in ["Drive", "DriveVisual"]
                for m in PRESETS for c in ["rules", "traffic"]]
    assert ids[2:] == expected and len(ids) == 22
    assert "glance/Drive-e-rules-v0" in ids and "glance/DriveVisual-e-rules-v0" in ids
    for env_id in ids:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps is None  # no registered TimeLimit
        if env_id.count("-") == 3:
            _, m, c, _ = env_id.split("/")[1].split("-")
            assert spec.kwargs == {"map": m, "critic": c}
    env = gym.make("glance/Drive-e-traffic-v0")
    assert env.unwrapped.config["map"] == "e" and env.unwrapped.config["critic"] == "traffic"
    # Drive-v0 stays the paper's experiment.
    assert gym.make("glance/Drive-v0").unwrapped.config["map"] == "c"
    assert gym.make("glance/Drive-v0").unwrapped.config["critic"] == "rules"


@pytest.mark.parametrize("env_id", glance_rl.registry_ids())
def test_every_registered_id_passes_the_checker_with_warnings_as_errors(env_id):
    kwargs = VISUAL if "Visual" in env_id else {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, **kwargs)
        check_env(env.unwrapped, skip_render_check=True)
        # The wrapped environment too (Gymnasium's own checker and order wrappers).
        env.reset(seed=1)
        env.step(env.action_space.sample())


@pytest.mark.parametrize("env_id,kwargs", [("glance/Drive-v0", {}), ("glance/DriveVisual-v0", VISUAL)])
def test_both_render_modes_pass_the_checker(env_id, kwargs):
    for mode in ["rgb_array", "ansi"]:
        check_env(gym.make(env_id, render_mode=mode, **kwargs).unwrapped)


def rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs.tolist() if isinstance(obs, np.ndarray) else obs["periphery"].tolist(), info["state"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(int(a))
        flat = obs.tolist() if isinstance(obs, np.ndarray) else obs["periphery"].tolist()
        out.append((flat, r, term, trunc, info["state"], env.unwrapped.pose()
                    if hasattr(env.unwrapped, "pose") else None))
    return out


@pytest.mark.parametrize("env_id,kwargs", [("glance/Drive-v0", {}), ("glance/DriveVisual-v0", VISUAL)])
def test_same_seed_same_trajectory(env_id, kwargs):
    actions = np.random.default_rng(7).integers(0, 28, size=50)
    a = rollout(gym.make(env_id, **kwargs), 11, actions)
    b = rollout(gym.make(env_id, **kwargs), 11, actions)
    c = rollout(gym.make(env_id, **kwargs), 12, actions)
    assert a == b
    assert a != c


def test_a_seeded_reset_restarts_the_stream_and_an_unseeded_one_goes_on():
    env = gym.make("glance/Drive-v0")
    actions = np.random.default_rng(3).integers(0, 28, size=30)
    first = rollout(env, 5, actions)
    assert rollout(env, 5, actions) == first
    env.reset(seed=5)
    starts = set()
    for _ in range(20):
        env.reset()
        starts.add(env.unwrapped.pose())
    assert len(starts) > 1


def test_episodes_truncate_at_episode_steps_and_never_terminate():
    env = gym.make("glance/Drive-v0", episode_steps=7)
    env.reset(seed=1)
    flags = [env.step(6)[2:4] for _ in range(7)]
    assert flags == [(False, False)] * 6 + [(False, True)]


def test_the_observation_is_the_seven_digit_state():
    env = gym.make("glance/Drive-v0")
    obs, info = env.reset(seed=2)
    for a in np.random.default_rng(0).integers(0, 28, size=200):
        digits = "".join(str(d) for d in obs[:6]) + "923"[obs[6]]
        assert digits == info["state"]
        assert glance_rl.state_index(info["state"]) == info["state_index"]
        obs, _, _, _, info = env.step(int(a))


def test_attending_shows_lights_and_not_attending_never_does():
    env = gym.make("glance/Drive-v0", map="a")
    rng = np.random.default_rng(0)
    for attention, expected in [("FR", {"2", "3", "9"}), ("N", {"9"})]:
        env.reset(seed=1)
        seen = set()
        for _ in range(3000):
            motor = glance_rl.MOTORS[rng.integers(3)]
            _, _, _, trunc, info = env.step(glance_rl.encode_action(motor, attention))
            seen.add(info["state"][6])
            if trunc:
                env.reset()
        assert seen == expected


@pytest.mark.parametrize("num_envs", [1, 5])
def test_vector_env_matches_single_envs_with_the_same_seeds_and_actions(num_envs):
    steps = 9
    venv = gym.make_vec("glance/Drive-v0", num_envs=num_envs, vectorization_mode="vector_entry_point",
                        episode_steps=steps, critic="traffic", info_strings=True)
    assert isinstance(venv, gym.vector.VectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    singles = [gym.make("glance/Drive-v0", episode_steps=steps, critic="traffic") for _ in range(num_envs)]
    vobs, vinfo = venv.reset(seed=100)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=100 + i)
        assert (vobs[i] == obs).all() and vinfo["state_index"][i] == info["state_index"]
    rng = np.random.default_rng(1)
    ended = [False] * num_envs
    for _ in range(3 * steps + 2):
        actions = rng.integers(0, 28, size=num_envs)
        vobs, vr, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:  # next-step autoreset: this step resets
                obs, info = env.reset()
                r, term, trunc = 0.0, False, False
            else:
                obs, r, term, trunc, info = env.step(int(actions[i]))
            assert (vobs[i] == obs).all()
            assert (vr[i], vterm[i], vtrunc[i]) == (r, term, trunc)
            assert vinfo["state"][i] == info["state"]
            assert vinfo["state_index"][i] == info["state_index"]
            assert vinfo["_state_index"][i]
            ended[i] = trunc
    assert venv.observation_space.contains(vobs)


def test_vector_env_refuses_bad_actions_without_stepping():
    venv = gym.make_vec("glance/Drive-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=1)
    with pytest.raises(ValueError, match="action 28 is not an action: actions are 0 to 27"):
        venv.step(np.array([0, 28, 1]))
    with pytest.raises(ValueError, match="give 3 integer actions"):
        venv.step(np.array([0, 1]))
    with pytest.raises(ValueError, match="2 seeds for 3 environments"):
        venv.reset(seed=[1, 2])


def test_vector_info_has_no_strings_unless_asked():
    venv = gym.make_vec("glance/Drive-v0", num_envs=4, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    info = venv.step(np.zeros(4, dtype=np.int64))[4]
    assert "state" not in info
    assert all(isinstance(v, np.ndarray) and v.shape == (4,) for v in info.values())


def test_rgb_array_draws_the_agent_and_its_attention():
    env = gym.make("glance/Drive-v0", render_mode="rgb_array", map="c")
    env.reset(seed=3)
    before = env.render()
    assert before.dtype == np.uint8 and before.ndim == 3 and before.shape[2] == 3
    env.step(glance_rl.encode_action("N", "FF"))
    after = env.render()
    assert before.shape == after.shape
    assert (before != after).any()  # the attended cell is framed


def test_ansi_marks_the_agent_field_of_view_and_attention():
    env = gym.make("glance/Drive-v0", render_mode="ansi", map="a")
    _, info = env.reset(seed=3)
    env.step(glance_rl.encode_action("N", "FF"))
    text = env.render()
    assert "\x1b[30;43m" in text and "\x1b[37;44m" in text
    assert "attended FF" in text and "step 1/100" in text


def test_bad_render_mode_and_options_name_themselves():
    for make in [lambda **k: glance_rl.DriveEnv(**k), lambda **k: glance_rl.DriveVectorEnv(2, **k),
                 lambda **k: glance_rl.DriveVisualEnv(**k, **VISUAL)]:
        with pytest.raises(ValueError, match="render_mode 'human' is not supported: glance_rl opens no window"):
            make(render_mode="human")
    # Through gym.make, Gymnasium's HumanRendering shows the rgb_array frames
    # in a window (with pygame, an optional dependency; not opened here).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("glance/Drive-v0", render_mode="human")
    assert isinstance(env, gym.wrappers.HumanRendering)
    assert env.unwrapped.render_mode == "rgb_array"
    with pytest.raises(ValueError, match="render_mode 'window' is not one of rgb_array, ansi"):
        glance_rl.DriveEnv(render_mode="window")
    with pytest.raises(ValueError, match=r"reset options \['pose'\]"):
        glance_rl.DriveEnv().reset(options={"pose": 1})


def test_visual_observation_is_the_fovea_and_the_gist():
    env = gym.make("glance/DriveVisual-v0", **VISUAL)
    obs, info = env.reset(seed=4)
    assert obs["periphery"].shape == (544,) and obs["periphery"].dtype == np.float32
    assert not obs["fovea"].any()  # nothing attended yet
    obs, _, _, _, info = env.step(glance_rl.encode_action("N", "F"))
    assert obs["fovea"].any()
    assert info["image"].shape == (64, 96, 3) and info["image"].dtype == np.uint8
    # The periphery is the GIST of the image (info holds it rounded to uint8).
    assert np.allclose(obs["periphery"], glance_rl.gist(info["image"]), rtol=0.02, atol=1e-3)



def test_the_docs_page_holds_each_environments_docstring():
    import inspect
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[2] / "docs" / "python.md").read_text()
    for cls in [glance_rl.DriveEnv, glance_rl.DriveVectorEnv, glance_rl.DriveVisualEnv]:
        doc = inspect.cleandoc(cls.__doc__)
        for heading in ["Description", "Action Space", "Observation Space", "Rewards",
                        "Starting State", "Episode End", "Arguments", "Registered ids",
                        "Version History"]:
            assert f"## {heading}" in doc, (cls.__name__, heading)
        first, rest = doc.split("\n", 1)
        body = re.sub(r"^## ", "#### ", rest.strip(), flags=re.M)
        assert f"### `glance_rl.{cls.__name__}`\n\n{first}\n\n{body}\n" in page, cls.__name__
        assert page.count(f"### `glance_rl.{cls.__name__}`\n") == 1, cls.__name__
    for env_id in glance_rl.registry_ids():
        assert f"`{env_id}`" in page, env_id


def test_the_visual_environment_on_map_e_attends_one_cell_only():
    for keys in [{"attention_cells": 2}, {"attention": "oracle"}, {"attention_cells": 0}]:
        with pytest.raises(ValueError, match="the visual environment attends one cell"):
            glance_rl.DriveVisualEnv(map="e", critic="traffic", train_images=20, **keys)
    env = glance_rl.DriveEnv(map="e", critic="traffic", attention_cells=2)
    env.reset(seed=1)


def test_road_user_keys_put_cars_on_any_map_and_report_collisions():
    # Unset, map c is the paper's world: no collision key in info.
    env = glance_rl.DriveEnv(map="c", critic="traffic")
    env.reset(seed=1)
    assert "collision" not in env.step(0)[4]
    assert env.unwrapped.config["cars"] is None
    # cars=N on map c: cars drive, and driving blindly into them is a
    # collision that earns collision_reward (the observation is the road-user
    # state: six occupancy integers, the attended location and its content).
    env = glance_rl.DriveEnv(map="c", critic="traffic", cars=20, collision_reward=-7.0,
                             episode_steps=400)
    assert env.unwrapped.config["cars"] == 20
    env.reset(seed=3)
    forward = glance_rl.encode_action("F", "N")
    rng = np.random.default_rng(0)
    collisions = 0
    for _ in range(4000):
        action = forward if rng.random() < 0.7 else int(rng.integers(28))
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs.shape == (8,)
        if info["collision"]:
            collisions += 1
            assert reward == -7.0
        if terminated or truncated:
            env.reset()
    assert collisions > 0
    # The vector environment reports them per environment, with their mask.
    vec = glance_rl.DriveVectorEnv(num_envs=3, map="c", critic="traffic", cars=5)
    vec.reset(seed=1)
    info = vec.step(np.zeros(3, dtype=np.int64))[4]
    assert info["collision"].shape == (3,) and info["_collision"].all()
    # Map e without its road users is the paper's world again, rule critic included.
    glance_rl.DriveEnv(map="e", critic="rules", cars=0, pedestrian_p=0.0).reset(seed=1)


def test_road_user_keys_the_map_cannot_hold_are_refused_by_name():
    with pytest.raises(ValueError, match="cars = 100000: map c has"):
        glance_rl.DriveEnv(map="c", critic="traffic", cars=100_000)
    with pytest.raises(ValueError, match="pedestrian_p = 0.2: map c has no crossing"):
        glance_rl.DriveEnv(map="c", critic="traffic", pedestrian_p=0.2)
    with pytest.raises(ValueError, match="car_red_run_p = 1.5 is outside"):
        glance_rl.DriveEnv(map="e", critic="traffic", car_red_run_p=1.5)
    # The sight keys: sets need the traffic critic (the rules name one cell),
    # the baselines are a learner's, and a paper map keeps the paper's sight.
    with pytest.raises(ValueError, match="attention_cells = 2 needs critic = \"traffic\""):
        glance_rl.DriveEnv(map="e", critic="rules", attention_cells=2)
    with pytest.raises(ValueError, match="attention = \"random\" is a learner's baseline"):
        glance_rl.DriveEnv(map="e", critic="traffic", attention="random")
    with pytest.raises(ValueError, match="attention_cells = 2 on map c: .* seven digits"):
        glance_rl.DriveEnv(map="c", critic="traffic", attention_cells=2)
    with pytest.raises(ValueError, match="attends one cell"):
        glance_rl.DriveVisualEnv(map="c", critic="traffic", attention="oracle", train_images=20)
