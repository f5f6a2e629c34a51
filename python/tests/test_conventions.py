"""What Gymnasium users expect: the spec's episode length, TimeAwareObservation,
configuration dicts, call/get_attr/set_attr on the native vector environment,
pickling and copying mid-episode, NumPy scalars and named argument errors."""

import copy
import pickle
import subprocess
import sys
import textwrap

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest

import glance_rl

VISUAL = {"train_images": 60}


# --- the spec's episode length ---------------------------------------------------------------

@pytest.mark.parametrize("env_id", ["glance/Drive-v0", "glance/Drive-b-traffic-v0"])
def test_spec_max_episode_steps_is_the_episode_length(env_id):
    assert gym.make(env_id).spec.max_episode_steps == 100
    env = gym.make(env_id, episode_steps=250)
    assert env.spec.max_episode_steps == 250 and env.unwrapped.spec.max_episode_steps == 250
    # No TimeLimit cuts a long episode short: truncation is the environment's own.
    env.reset(seed=1)
    flags = [env.step(27)[3] for _ in range(250)]
    assert flags == [False] * 249 + [True]
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", episode_steps=40)
    assert venv.spec.max_episode_steps == 40


def test_an_explicit_time_limit_still_wins():
    env = gym.make("glance/Drive-v0", max_episode_steps=10)
    assert env.spec.max_episode_steps == 10


def test_time_aware_observation_takes_the_env():
    env = gym.wrappers.TimeAwareObservation(gym.make("glance/Drive-v0", episode_steps=30))
    obs, _ = env.reset(seed=3)
    for t in range(1, 31):
        obs, _, _, trunc, _ = env.step(0)
    assert trunc and env.max_timesteps == 30


# --- configuration dicts -----------------------------------------------------------------------

def test_default_config_round_trips_through_config():
    d = glance_rl.default_config()
    assert set(d) == set(glance_rl.ENV_KEYS)
    assert d["map"] == "c" and d["critic"] == "rules" and d["episode_steps"] == 100
    assert d["light_flip_p"] is None and d["off_road_reward"] == -2.0
    env = glance_rl.DriveEnv(config=d)
    assert env.config["light_flip_p"] == 0.1  # resolved: map c sets none
    assert {k: v for k, v in env.config.items() if k != "light_flip_p"} == \
        {k: v for k, v in d.items() if k != "light_flip_p"}
    assert glance_rl.default_config("glance/Drive-e-traffic-v0")["map"] == "e"
    v = glance_rl.default_config("glance/DriveVisual-v0")
    assert v["train_images"] == 1500 and v["bottom_up"] is False and v["classifier_seed"] == 1
    assert glance_rl.DriveEnv.default_config() == d


def test_config_and_keywords_combine_and_read_back():
    env = gym.make("glance/Drive-v0", config={"map": "a", "critic": "traffic"}, episode_steps=20)
    c = env.unwrapped.config
    assert (c["map"], c["critic"], c["episode_steps"]) == ("a", "traffic", 20)
    venv = glance_rl.DriveVectorEnv(4, config={"map": "d"}, light_flip_p=0.3)
    assert venv.config["map"] == "d" and venv.config["light_flip_p"] == 0.3
    vis = glance_rl.DriveVisualEnv(config={"map": "b", **VISUAL, "classifier_seed": 2})
    assert vis.config["map"] == "b" and vis.config["train_images"] == 60
    assert vis.config["classifier_seed"] == 2
    with pytest.raises(TypeError, match="map is given twice"):
        glance_rl.DriveEnv(config={"map": "a"}, map="b")
    with pytest.raises(TypeError, match="unexpected keyword `alpha`"):
        glance_rl.DriveEnv(config={"alpha": 0.1})
    with pytest.raises(TypeError, match="config is a dict of keywords, not a str"):
        glance_rl.DriveEnv(config="map = 'a'")


# --- call / get_attr / set_attr ----------------------------------------------------------------

def test_call_get_attr_set_attr_on_the_native_vector_env():
    venv = gym.make_vec("glance/Drive-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        render_mode="ansi")
    venv.reset(seed=5)
    singles = [gym.make("glance/Drive-v0") for _ in range(3)]
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    assert venv.call("pose") == tuple(e.unwrapped.pose() for e in singles)
    assert venv.call("field_of_view") == tuple(e.unwrapped.field_of_view() for e in singles)
    assert venv.get_attr("episode_steps") == (100, 100, 100)
    assert venv.get_attr("render_mode") == ("ansi",) * 3
    assert all("step 0/100" in t for t in venv.call("render"))
    venv.set_attr("label", ["x", "y", "z"])
    assert venv.get_attr("label") == ("x", "y", "z")
    venv.set_attr("weight", 2)
    assert venv.get_attr("weight") == (2, 2, 2)
    with pytest.raises(ValueError, match="2 values of label for 3 environments"):
        venv.set_attr("label", ["a", "b"])
    with pytest.raises(AttributeError, match="episode_steps of a native vector environment's environment cannot be set"):
        venv.set_attr("episode_steps", 5)
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")


# --- pickle, deepcopy, cloudpickle ------------------------------------------------------------

def single_trace(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(int(a))
        flat = obs if isinstance(obs, np.ndarray) else np.concatenate(
            [obs["fovea"].ravel().astype(np.float64), obs["periphery"].astype(np.float64)])
        out.append((flat.tolist(), r, term, trunc, info["state"], env.unwrapped.pose()))
        if trunc:
            obs, info = env.reset()
            out.append(("reset", info["state"], env.unwrapped.pose()))
    return out


def vector_trace(venv, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        out.append((obs.tolist(), r.tolist(), term.tolist(), trunc.tolist(),
                    info["state_index"].tolist(), venv.call("pose")))
    return out


COPIES = {
    "pickle": lambda e: pickle.loads(pickle.dumps(e)),
    "deepcopy": copy.deepcopy,
    "cloudpickle": lambda e: cloudpickle.loads(cloudpickle.dumps(e)),
}


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("env_id,kwargs", [
    ("glance/Drive-v0", {"episode_steps": 15}),
    ("glance/Drive-e-traffic-v0", {"episode_steps": 15}),  # cars and pedestrians
    ("glance/DriveVisual-v0", {**VISUAL, "episode_steps": 8}),
    ("glance/DriveVisual-e-traffic-v0", {**VISUAL, "episode_steps": 8}),  # rendered road users
])
def test_a_copy_mid_episode_continues_identically(how, env_id, kwargs):
    rng = np.random.default_rng(4)
    env = gym.make(env_id, **kwargs)
    env.reset(seed=9)
    single_trace(env, rng.integers(0, 28, size=11))  # mid-episode, after one reset for the visual one
    twin = COPIES[how](env)
    assert twin.unwrapped is not env.unwrapped
    actions = rng.integers(0, 28, size=30)  # crosses episode ends: the random streams go on
    assert single_trace(twin, actions) == single_trace(env, actions)


@pytest.mark.parametrize("how", COPIES)
def test_a_vector_copy_mid_episode_continues_identically(how):
    venv = gym.make_vec("glance/Drive-v0", num_envs=5, vectorization_mode="vector_entry_point",
                        episode_steps=7, map="e", critic="traffic")
    venv.reset(seed=1)
    rng = np.random.default_rng(2)
    vector_trace(venv, rng.integers(0, 28, size=(13, 5)))  # two of them pending an autoreset
    twin = COPIES[how](venv)
    actions = rng.integers(0, 28, size=(20, 5))
    assert vector_trace(twin, actions) == vector_trace(venv, actions)
    assert twin.spec.max_episode_steps == 7


def test_the_raw_core_objects_pickle_and_bad_bytes_are_refused():
    core = glance_rl._core.Drive({"map": "a"}, 2, True)
    core.reset([1, 2])
    twin = pickle.loads(pickle.dumps(core))
    assert twin.pose(1) == core.pose(1) and twin.config_toml == core.config_toml
    with pytest.raises(ValueError, match="not a saved glance_rl Drive environment"):
        glance_rl._core.Drive._from_state(b"{}")
    visual_bytes = pickle.dumps(glance_rl._core.DriveVisual({}, False, 20))
    with pytest.raises(ValueError, match="a saved DriveVisual environment, not a Drive one"):
        glance_rl._core.Drive._from_state(pickle.loads(visual_bytes).__getstate__())


def test_a_changed_map_file_is_refused_on_unpickling(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(open(f"{_repo()}/maps/a.toml").read())
    env = glance_rl.DriveEnv(map=str(path))
    env.reset(seed=1)
    data = pickle.dumps(env)
    path.write_text(open(f"{_repo()}/maps/b.toml").read())
    with pytest.raises(ValueError, match="is not the map the environment was saved on"):
        pickle.loads(data)


def _repo():
    from pathlib import Path
    return Path(__file__).resolve().parents[2]


# --- NumPy scalars and named argument errors ---------------------------------------------------

def test_numpy_scalars_are_accepted_everywhere():
    r = glance_rl.train({"episodes": np.int64(5), "eval_episodes": np.int32(1),
                         "alpha": np.float32(0.5), "gamma": np.float64(0.9), "seed": np.uint64(3)})
    assert len(r.episodes["episode"]) == 5 and r.config["seed"] == 3
    assert r.config["alpha"] == 0.5
    env = glance_rl.DriveEnv(episode_steps=np.int64(12), light_flip_p=np.float32(0.25))
    assert env.config["episode_steps"] == 12 and env.config["light_flip_p"] == 0.25
    obs, _ = env.reset(seed=np.int64(4))
    same, _ = glance_rl.DriveEnv(episode_steps=12, light_flip_p=0.25).reset(seed=4)
    assert (obs == same).all()
    env.step(np.int64(3))
    env.step(np.uint8(5))
    env.step(np.array(6))
    venv = glance_rl.DriveVectorEnv(np.int64(3))
    venv.reset(seed=[np.int64(1), np.int32(2), 3])
    venv.step(np.array([1, 2, 3], dtype=np.uint8))
    assert glance_rl.decode_action(np.int64(2)) == ("F", "FR")
    assert glance_rl.state_code(np.int16(0)) == "0000009"
    vis = glance_rl.DriveVisualEnv(train_images=np.int64(20), classifier_seed=np.uint32(2))
    vis.reset(seed=np.int64(1))
    vis.step(np.int64(4))
    img = np.zeros((64, 64, 3), np.uint8)
    img[20:30, 20:30] = 255
    assert len(glance_rl.saliency(img, fixations=np.int64(2)).fixations["x"]) <= 2


@pytest.mark.parametrize("call,error,message", [
    (lambda: glance_rl.DriveVectorEnv(num_envs=-1), ValueError, "num_envs = -1: give an integer ≥ 0"),
    (lambda: glance_rl.DriveVectorEnv(num_envs=0), ValueError, "num_envs = 0: give at least one environment"),
    (lambda: glance_rl.DriveVectorEnv(num_envs=2**70), OverflowError, "num_envs = 1180591620717411303424 is too large"),
    (lambda: glance_rl.DriveVectorEnv(num_envs=2.0), TypeError, "num_envs = 2.0: give an integer, not a float"),
    (lambda: glance_rl.DriveEnv(episode_steps=-3), ValueError, "episode_steps"),
    (lambda: glance_rl.DriveEnv(episode_steps=2**70), OverflowError, "episode_steps = 1180591620717411303424 is too large"),
    (lambda: glance_rl.train({"episodes": np.int64(-2)}), ValueError, "episodes"),
    (lambda: glance_rl.DriveEnv().reset(seed=-1), ValueError, "seed = -1: give an integer ≥ 0"),
    (lambda: glance_rl.DriveEnv().reset(seed=2**64), OverflowError, "seed = 18446744073709551616 is too large"),
    (lambda: glance_rl.DriveVectorEnv(2).reset(seed=[1, -1]), ValueError, r"seed\[1\] = -1"),
    (lambda: glance_rl.DriveEnv().step(-1), ValueError, "action -1 is not an action"),
    (lambda: glance_rl.DriveEnv().step(2**70), ValueError, "action 1180591620717411303424 is not an action"),
    (lambda: glance_rl.DriveEnv().step(1.5), TypeError, "action = 1.5: give an integer action"),
    (lambda: glance_rl.DriveVisualEnv(train_images=-5), ValueError, "train_images = -5: give an integer ≥ 0"),
    (lambda: glance_rl.DriveVisualEnv(classifier_seed=-5), ValueError, "classifier_seed = -5"),
    (lambda: glance_rl.decode_action(2**70), OverflowError, "i = 1180591620717411303424 is out of range"),
    (lambda: glance_rl.saliency(np.zeros((64, 64, 3), np.uint8), fixations=-1), ValueError, "fixations = -1"),
    (lambda: glance_rl.saliency(np.zeros((64, 64, 3), np.uint8), fixations=5000), ValueError,
     "fixations = 5000: an image of 64×64 pixels has at most 4096"),
])
def test_bad_integers_name_their_parameter(call, error, message):
    with pytest.raises(error, match=message):
        call()


# Calls that would ask for more memory than there is: each runs in a child
# interpreter, which must raise a ValueError naming the parameter and exit
# normally (an abort would exit with 134).
OVERSIZED = {
    "num_envs": "glance_rl.DriveVectorEnv(num_envs=10**12)",
    "num_envs (core)": "glance_rl._core.Drive({}, 10**12, True)",
}


@pytest.mark.parametrize("name", OVERSIZED)
def test_oversized_arguments_are_value_errors_not_aborts(name):
    code = textwrap.dedent(f"""
        import glance_rl
        try:
            {OVERSIZED[name]}
        except ValueError as e:
            print("ValueError:", e)
            raise SystemExit(3)
        raise SystemExit(0)
    """)
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert child.returncode == 3, (child.returncode, child.stdout, child.stderr[-2000:])
    assert "num_envs = 1000000000000" in child.stdout
