"""The examples run, with small budgets, and reach what they claim."""

import csv
import importlib.util
import os
from pathlib import Path

import pytest

import glance_rl

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("seed", [1, 2])
def test_q_learning_in_plain_python_recovers_table2(seed, capsys):
    rows = load("q_learning").main(["--episodes", "300", "--seed", str(seed)])
    assert [r["state"] for r in rows] == ["0001019", "1010002", "1010003", "1011019"]
    assert all(r["matched"] for r in rows), rows
    assert "| 0001019 | F+FR | F+FR | yes |" in capsys.readouterr().out


def test_q_learning_reports_rows_it_did_not_recover():
    # Ten episodes of mostly random actions cannot find Table 2.
    rows = load("q_learning").main(["--episodes", "10", "--seed", "1"])
    assert not all(r["matched"] for r in rows)


def test_ray_sweep_on_a_local_ray_matches_direct_runs(tmp_path):
    if os.environ.get("GLANCE_REQUIRE_RAY") != "1":
        pytest.importorskip("ray")
    ray_sweep = load("ray_sweep")
    out = tmp_path / "sweep.csv"
    rows = ray_sweep.main(["--num-cpus", "2", "--episodes", "20", "--seeds", "2",
                           "--alpha", "0.3", "--critic", "rules", "traffic", "--out", str(out)])
    assert [(r["critic"], r["seed"]) for r in rows] == [
        ("rules", 1), ("rules", 2), ("traffic", 1), ("traffic", 2)]
    with open(out) as f:
        written = list(csv.DictReader(f))
    assert len(written) == 4 and written[0]["critic"] == "rules"
    # A trial on a Ray worker gives the numbers of the same run here.
    for row in rows:
        direct = ray_sweep.trial({"alpha": 0.3, "critic": row["critic"], "seed": row["seed"],
                                  "episodes": 20})
        assert direct == {k: row[k] for k in direct}


def test_the_vector_benchmark_runs_every_contender(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "vector_env", Path(__file__).resolve().parents[1] / "benchmarks" / "vector_env.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "bench.json"
    report = bench.main(["--num-envs", "8", "--seconds", "0.05", "--repeats", "1", "--out", str(out)])
    assert set(report["results"]) == {"glance-native", "glance-sync", "frozenlake-sync"}
    assert all(r["median_steps_per_s"] > 0 for r in report["results"].values())
    assert out.exists()
