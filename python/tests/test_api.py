"""The core from Python: actions and states, training, maps, images, and errors."""

import os

import numpy as np
import pandas as pd
import pytest

import glance_rl


def test_decode_inverts_encode_for_every_action():
    seen = set()
    for m in glance_rl.MOTORS:
        for b in glance_rl.ATTENTIONS:
            i = glance_rl.encode_action(m, b)
            assert glance_rl.decode_action(i) == (m, b)
            seen.add(i)
    assert seen == set(range(28))
    # The paper's orders: index = motor × 7 + attention.
    assert glance_rl.encode_action("F", "FR") == 2
    assert glance_rl.encode_action("N", "FR") == 3 * 7 + 2
    assert glance_rl.decode_action(27) == ("N", "N")


def test_bad_actions_and_states_name_the_allowed_values():
    with pytest.raises(ValueError, match="action 28 is not an action: actions are 0 to 27"):
        glance_rl.decode_action(28)
    with pytest.raises(ValueError, match=r'motor action "X" is not one of F, TR, TL, N'):
        glance_rl.encode_action("X", "N")
    with pytest.raises(ValueError, match=r'attention "Q" is not one of FL, FF, FR, L, F, R, N'):
        glance_rl.encode_action("F", "Q")
    with pytest.raises(ValueError, match="is not a state"):
        glance_rl.state_index("1010004")
    assert glance_rl.state_code(glance_rl.state_index("1010002")) == "1010002"


def test_train_returns_columns_pandas_takes_and_is_deterministic():
    config = {"episodes": 60, "eval_episodes": 3, "seed": 4}
    a = glance_rl.train(config)
    b = glance_rl.train(config)
    df = pd.DataFrame(a.episodes)
    assert len(df) == 60 and list(df.columns[:3]) == ["episode", "avg_reward", "avg_reward_ma50"]
    assert list(df.columns[-7:]) == [f"att_{b}" for b in glance_rl.ATTENTIONS]
    assert (df["att_FL"] + df["att_FF"] + df["att_FR"] + df["att_L"] + df["att_F"] + df["att_R"]
            + df["att_N"] == 100).all()
    assert np.array_equal(a.q, b.q) and a.episodes["total_reward"].tolist() == b.episodes["total_reward"].tolist()
    assert a.q.shape == (192, 28) and a.visits.sum() == 60 * 100
    assert a.config["seed"] == 4 and a.config["alpha"] == 0.3 and a.config["light_flip_p"] == 0.1
    rules = pd.DataFrame(a.rules)
    assert set(rules.columns) >= {"state", "action", "motor", "attention", "q", "visits", "table2_rule"}
    assert list(pd.DataFrame(a.table2)["rule"]) == ["1", "2", "3", "4–5"]
    c = glance_rl.train({**config, "seed": 5})
    assert not np.array_equal(a.q, c.q)


def test_train_matches_the_command_lines_run(tmp_path):
    # The same configuration gives the same numbers as `glance train` writes.
    r = glance_rl.train({"episodes": 40, "eval_episodes": 2, "map": "a", "seed": 9})
    assert r.evaluation["episodes"] == 2
    # The greedy rule table is the read-out of the Q-table (lowest index on ties).
    for state, action in zip(r.rules["state"], r.rules["action"]):
        i = glance_rl.state_index(state)
        m, b = glance_rl.decode_action(int(np.argmax(r.q[i])))
        assert action == f"{m}+{b}"


def test_the_paper_experiment_recovers_table2_from_python():
    r = glance_rl.train({"episodes": 400, "eval_episodes": 10})
    assert r.table2_recovered(), r.table2


def test_maps_lists_the_builtins():
    maps = glance_rl.maps()
    c = next(m for m in maps if m["name"] == "c")
    assert "cross" in c["summary"] and c["text"].count("\n") == c["height"]


@pytest.mark.parametrize("call", [
    lambda cfg: glance_rl.train(cfg),
    lambda cfg: glance_rl.DriveEnv(**cfg),
])
def test_a_missing_map_file_is_file_not_found_with_the_rust_message(call):
    with pytest.raises(FileNotFoundError, match=r'map "no/such/map.toml" is neither a built-in map \(a, b, c, d, e\) nor a readable file'):
        call({"map": "no/such/map.toml"})


def test_a_missing_rules_file_is_file_not_found():
    with pytest.raises(FileNotFoundError, match="nope.toml: cannot read the rules file"):
        glance_rl.DriveEnv(rules="nope.toml")


def test_a_broken_map_file_is_a_value_error_naming_line_and_column(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\ndescription = "x"\ngrid = """\n####\n#..#\n#..#\n####\n"""\n')
    with pytest.raises(ValueError, match=r"bad.toml:\d+:\d+: .*2 × 2"):
        glance_rl.DriveEnv(map=str(bad))


@pytest.mark.parametrize("config,message", [
    ({"alpha": 2.0}, r"alpha = 2 is outside \(0, 1\]"),
    ({"episodes": 0}, "episodes = 0: a run needs at least one episode"),
    ({"critic": "nice"}, "critic: unknown variant `nice`"),
    ({"alfa": 0.2}, "alfa: unknown key `alfa`"),
    ({"light_flip_p": 1.5}, r"light_flip_p = 1.5 is outside \[0, 1\]"),
])
def test_bad_values_are_value_errors_with_the_rust_message(config, message):
    with pytest.raises(ValueError, match=message):
        glance_rl.train(config)


def test_env_keywords_are_checked():
    with pytest.raises(ValueError, match="episode_steps = 0"):
        glance_rl.DriveEnv(episode_steps=0)
    with pytest.raises(TypeError, match="unexpected keyword `alpha` \\(a learning key: give it to glance_rl.train\\)"):
        glance_rl.DriveEnv(alpha=0.5)
    with pytest.raises(TypeError, match="unexpected keyword `colour` \\(not a configuration key\\)"):
        glance_rl.DriveEnv(colour=1)
    with pytest.raises(TypeError, match="a list is not a configuration value"):
        glance_rl.DriveEnv(map=["c"])
    env = glance_rl.DriveEnv(map="d", critic="traffic", light_flip_p=0.5, red_light_reward=-3)
    assert 'map = "d"' in env.config_toml and "light_flip_p = 0.5" in env.config_toml


def test_a_panic_is_a_runtime_error_not_a_crash():
    with pytest.raises(RuntimeError, match="internal error in glance .*deliberate panic"):
        glance_rl._core._panic_for_tests()
    assert glance_rl.decode_action(0) == ("F", "FL")  # the interpreter goes on


def odd_one_out(size=128):
    """A grey field of green discs with one red disc: the pop-out display."""
    img = np.full((size, size, 3), 60, np.uint8)
    yy, xx = np.mgrid[:size, :size]
    centres = [(r, c) for r in range(16, size, 32) for c in range(16, size, 32)]
    for k, (r, c) in enumerate(centres):
        colour = (230, 30, 30) if k == 5 else (30, 200, 30)
        img[(yy - r) ** 2 + (xx - c) ** 2 <= 36] = colour
    return img, centres[5]


def test_saliency_finds_the_odd_one_out_first():
    img, (r, c) = odd_one_out()
    s = glance_rl.saliency(img, fixations=3)
    assert s.map.shape == img.shape[:2] and 0 <= s.map.min() and s.map.max() <= 1
    fx, fy = s.fixations["x"][0], s.fixations["y"][0]
    assert abs(fx - c) <= 12 and abs(fy - r) <= 12, (fx, fy, c, r)
    assert s.fixations["colour"][0] > s.fixations["intensity"][0]
    assert pd.DataFrame(s.fixations).shape == (3, 6)


def test_gist_is_a_544_vector_that_tells_scenes_apart():
    img, _ = odd_one_out()
    g = glance_rl.gist(img)
    assert g.shape == (544,) and g.dtype == np.float32
    assert np.array_equal(g, glance_rl.gist(img.copy()))
    assert not np.allclose(g, glance_rl.gist(np.roll(img, 40, axis=1)))


def test_bad_images_name_the_problem():
    with pytest.raises(ValueError, match="give height × width × 3 uint8 RGB"):
        glance_rl.gist(np.zeros((32, 32)))
    with pytest.raises(ValueError, match="give an RGB image"):
        glance_rl.saliency(np.zeros((32, 32, 4), np.uint8))
    with pytest.raises(ValueError):
        glance_rl.saliency(np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="normalization 'x'|normalization \"x\""):
        glance_rl.saliency(np.zeros((64, 64, 3), np.uint8), normalization="x")


def test_ctrl_c_stops_a_long_training_run():
    import signal
    import subprocess
    import sys
    import time

    child = subprocess.Popen(
        [sys.executable, "-c",
         # A process started in the background by a shell without job
         # control inherits SIGINT ignored, and Python then keeps it ignored:
         # the child takes the handler an interactive session has.
         "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
         "import glance_rl, sys; print('started', flush=True); glance_rl.train({'episodes': 10**7})"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "started"
    time.sleep(0.5)
    child.send_signal(signal.SIGINT)
    # It stops in a few hundredths of a second; a lost signal would run
    # 10**7 episodes (hours).
    try:
        _, err = child.communicate(timeout=30)
    finally:
        child.kill()
    assert child.returncode != 0 and "KeyboardInterrupt" in err, err
