"""``evaluate sweep`` end to end through the CLI, the trajectory cache, and ``evaluate bag`` dispatch."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EVALUATE = str(ROOT / ".venv" / "bin" / "evaluate")


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory) -> Path:
    """A tiny checkpoint trained here (the brief's recipe, ~10 s)."""
    from gr_drl_ros.training.train import config_from_dict, train

    out = tmp_path_factory.mktemp("tiny_td3")
    train(config_from_dict({"total_steps": 600, "start_steps": 200, "eval_every": 600, "eval_episodes": 2,
                            "batch_size": 32, "hidden1": 32, "hidden2": 32}), out, progress=False)
    assert (out / "best.pt").is_file()
    return out / "best.pt"


def _run(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([EVALUATE, *args], capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)


def test_small_sweep_writes_tables_json_and_plots_and_reuses_trajectories(tiny_model, tmp_path):
    out, cache = tmp_path / "results", tmp_path / "cache"
    args = ["sweep", "--trials", "3", "--tune-trials", "2", "--conditions", "sampling-100,gaussian-10db-50",
            "--model", str(tiny_model), "--out", str(out), "--cache", str(cache), "--max-steps", "60",
            "--workers", "2"]
    r = _run(*args)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["command"].startswith("evaluate sweep --trials 3")
    assert set(doc["worlds"]) == {"test_map", "test_map_dynamic"}
    assert doc["worlds"]["test_map"]["source"] == "sim_bridge/worlds/test_map.yaml"
    assert doc["worlds"]["test_map"]["navigation"]["cache"].startswith(str(cache))  # outside: as given
    assert {w["label"] for w in doc["worlds"].values()} == {"static", "dynamic"}
    for world in ("test_map", "test_map_dynamic"):
        assert list(doc["results"][world]) == ["sampling-100", "gaussian-10db-50"]
        assert doc["worlds"][world]["navigation"]["from_cache"] is False
        for cond in doc["results"][world].values():
            assert set(cond) == {"default", "maxutil", "advantage", "likelihood", "boltzmann", "cost", "cost_fmm",
                                 "nearest", "heading"}
            for rec in cond.values():
                assert rec["n"] == 3
                assert 0.0 <= rec["top1"] <= 1.0
                assert rec["acc_ovr"] == pytest.approx(1 - 2 * (1 - rec["top1"]) / 5)
                assert sum(map(sum, rec["confusion"])) == 3
                assert math.isfinite(rec["log_loss_online"]) and 0.0 <= rec["brier_online"] <= 2.0
    # temperatures were tuned (positive, from the grid) and recorded with each recogniser
    for name, rc in doc["recognizers"].items():
        assert rc["temperature"] == pytest.approx(doc["temperature_tuning"]["result"][name]["temperature"])
        assert rc["temperature"] > 0
    assert doc["recognizers"]["heading"]["kind"] == doc["recognizers"]["nearest"]["kind"] == "reference"
    # the references' fit ran over their own grids (radians for heading, metres for nearest)
    from gr_drl_ros.evaluation.tuning import temperature_grid

    for name in ("nearest", "heading"):
        fitted = doc["temperature_tuning"]["result"][name]["grid"]
        assert [T for T, _ in fitted] == pytest.approx(list(temperature_grid(name)))
    tables = (out / "tables.md").read_text()
    for heading in ("Table 1: partial observability", "Table 2: noise", "Table 3: recognition time",
                    "Table 4: recognition time, Gaussian noise", "Recognisers side by side"):
        assert heading in tables
    assert "0.94 / **" in tables  # the paper's dynamic acc at full observability beside ours
    for png in ("accuracy_vs_observability.png", "accuracy_vs_snr.png", "recognition_time.png",
                "accuracy_vs_fraction.png", "posteriors_test_map.png", "posteriors_test_map_dynamic.png"):
        assert (out / png).stat().st_size > 1000, png
    assert "test_map (static)" in r.stdout and "wall time" in r.stdout
    summary = (out / "summary.md").read_text()
    assert "GR_DRL maxutil (paper) | static" in summary and "worst top-1" in summary
    assert "reference floor: nearest goal | static" in summary and "are reference floors" in tables

    # the tables and the summary render again from the JSON alone
    rep = _run("report", str(out / "sweep.json"), "--out", str(tmp_path / "report"), "--no-plots", timeout=300)
    assert rep.returncode == 0, rep.stderr[-3000:]
    assert (tmp_path / "report" / "tables.md").read_text() == tables
    assert (tmp_path / "report" / "summary.md").read_text() == summary

    # the same command again: trajectories come from the cache and every figure repeats
    r2 = _run(*args, "--no-plots", "--out", str(tmp_path / "again"))
    assert r2.returncode == 0, r2.stderr[-3000:]
    doc2 = json.loads((tmp_path / "again" / "sweep.json").read_text())
    for world in doc["results"]:
        assert doc2["worlds"][world]["navigation"]["from_cache"] is True
        assert doc2["results"][world] == doc["results"][world]


def test_custom_goals_fixed_temperatures_one_worker(tiny_model, tmp_path):
    out = tmp_path / "results"
    r = _run("sweep", "--trials", "2", "--world", "test_map", "--goals", "A:3.6,3.8;B:0.4,4.2",
             "--conditions", "failure-50", "--recognizers", "maxutil,cost", "--temperature", "maxutil=10",
             "--score-floor", "3",
             "--temperature", "cost=0.5", "--tune-trials", "0", "--model", str(tiny_model), "--out", str(out),
             "--cache", str(tmp_path / "cache"), "--max-steps", "40", "--workers", "1", "--no-plots")
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["worlds"]["test_map"]["goals"] == [["A", 3.6, 3.8], ["B", 0.4, 4.2]]
    assert doc["recognizers"]["maxutil"]["temperature"] == 10.0
    assert doc["recognizers"]["maxutil"]["score_floor"] == 0.0  # raw Q takes no floor
    assert doc["recognizers"]["cost"]["temperature"] == 0.5
    res = doc["results"]["test_map"]["failure-50"]
    assert set(res) == {"maxutil", "cost"} and res["maxutil"]["n_goals"] == 2


def test_another_agent_drives_the_trials(tiny_model, tmp_path):
    """--agent-model: the trials are driven by another checkpoint than the recogniser's; with
    --tune-on agent, the tuning trials too."""
    out = tmp_path / "results"
    shipped = ROOT / "models" / "gr_drl_td3.pt"
    r = _run("sweep", "--trials", "2", "--world", "test_map", "--conditions", "sampling-100",
             "--recognizers", "likelihood", "--tune-trials", "1", "--tune-on", "agent", "--score-floor", "5",
             "--model", str(tiny_model), "--agent-model", str(shipped), "--out", str(out),
             "--cache", str(tmp_path / "cache"), "--max-steps", "40", "--workers", "1", "--no-plots")
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads((out / "sweep.json").read_text())
    # a file inside the checkout is named relative to it, one outside as it was given
    assert doc["model"]["path"] == str(tiny_model) and doc["agent_model"]["path"] == "models/gr_drl_td3.pt"
    assert doc["agent_model"]["sha256"] != doc["model"]["sha256"]
    cached = sorted((tmp_path / "cache").glob("*.npz"))
    assert len(cached) == 2  # the sweep's and the tuning trials: the agent drove both
    for path in cached:
        with np.load(path) as z:
            assert json.loads(str(z["meta"]))["model_sha256"] == doc["agent_model"]["sha256"]
    assert doc["temperature_tuning"]["driven_by"] == "agent"
    assert doc["recognizers"]["likelihood"]["score_floor"] == 5.0
    tables = (out / "tables.md").read_text()
    assert "The observed agent is another model: `models/gr_drl_td3.pt`" in tables
    # only the command line, as typed, names the checkout's absolute path
    assert str(ROOT) not in tables.replace(doc["command"], "")
    assert str(ROOT) not in json.dumps({k: v for k, v in doc.items() if k != "command"})


@pytest.mark.parametrize("args,needle", [
    (["sweep", "--conditions", "sampling-420"], "unknown condition 'sampling-420'"),
    (["sweep", "--agent-model", "/nonexistent/agent.pt"], "/nonexistent/agent.pt"),
    (["sweep", "--recognizers", "maxutil,oracle"], "unknown recogniser 'oracle'"),
    (["sweep", "--model", "/nonexistent/model.pt"], "/nonexistent/model.pt"),
    (["sweep", "--goals", "1,2;3"], "goal 2"),
    (["sweep", "--world", "/nonexistent/world.yaml"], "world file not found"),
    (["sweep", "--temperature", "maxutil=-1"], "maxutil=-1"),
    (["sweep", "--critic-head", "q3"], "--critic-head: got 'q3'; allowed: one of auto, q1, min"),
    (["sweep", "--score-floor", "-1"], "--score-floor: got -1.0; allowed: a finite number in [0, 1e6]"),
    (["sweep", "--ray", "127.0.0.1:1"], "--ray 127.0.0.1:1: no Ray head answers there"),
    (["sweep", "--ray", "ray://127.0.0.1:head"], "port 'head' is not a number"),
])
def test_bad_arguments_fail_with_a_clear_message(args, needle, tiny_model, tmp_path):
    if "--model" not in args:
        args = args + ["--model", str(tiny_model)]
    r = _run(*args, "--out", str(tmp_path / "o"), "--cache", str(tmp_path / "c"), timeout=300)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr
    assert "Traceback" not in r.stderr


def test_report_refuses_a_file_that_is_not_a_sweep(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text("[1, 2]")
    r = _run("report", str(bad), timeout=300)
    assert r.returncode == 2 and "not a sweep JSON" in r.stderr and "Traceback" not in r.stderr


def test_bag_subcommand_dispatches_to_the_bag_evaluator(tmp_path):
    r = _run("bag", str(tmp_path / "no_such_bag"), timeout=300)
    assert r.returncode == 2
    assert r.stderr.startswith("evaluate bag:") and "no_such_bag" in r.stderr
    h = _run("bag", "--help", timeout=300)
    assert h.returncode == 0 and "--measure" in h.stdout


def test_display_path_is_relative_inside_the_checkout_and_as_given_outside(tmp_path, monkeypatch):
    from gr_drl_ros.evaluation.sweep import display_path

    assert display_path(ROOT / "models" / "gr_drl_td3.pt") == "models/gr_drl_td3.pt"
    assert display_path(str(tmp_path / "m.pt")) == str(tmp_path / "m.pt")
    monkeypatch.chdir(ROOT / "docs")
    assert display_path("../models/gr_drl_td3.pt") == "models/gr_drl_td3.pt"
    assert display_path("../../elsewhere/m.pt") == "../../elsewhere/m.pt"


class _StraightAgent:
    """A hand-made agent: drives straight at 0.2 m/s and says it arrived after five steps."""

    def __init__(self):
        self.prev_cmd = (0.0, 0.0)
        self.steps = 0

    def drive(self, world, goal, seed):
        return _StraightAgent()

    def step(self, pose, ranges):
        from gr_drl_ros.core.navigator import NavCommand

        self.steps += 1
        if self.steps > 5:
            return NavCommand(0.0, 0.0, True, 0.0)
        self.prev_cmd = (0.2, 0.0)
        return NavCommand(0.2, 0.0, False, 1.0)

    def identity(self):
        return {"agent": "straight"}

    def describe(self):
        return {"agent": "straight"}


def test_any_agent_drives_the_trials(tmp_path):
    from gr_drl_ros.evaluation.trajectories import generate, load_or_generate
    from sim_bridge.world_config import load_world

    cfg = load_world("test_map")
    ts = generate(cfg, cfg.goals, _StraightAgent(), 2, seed0=3, max_steps=30, workers=1)
    assert ts.event_counts()["goal"] == 2 and ts.meta["agent"] == "straight"
    tr = ts.trial(0)
    assert len(tr["t"]) == 5 and np.allclose(tr["cmd"], [0.2, 0.0])
    assert np.allclose(tr["prev_cmd"][0], 0.0) and np.allclose(tr["prev_cmd"][1:], tr["cmd"][:-1])
    _, path, _ = load_or_generate(cfg, cfg.goals, _StraightAgent(), 2, tmp_path, seed0=3, max_steps=30, workers=1)
    assert path.is_file()


def test_agents_of_the_zoo_drive_one_sweep_each_and_make_the_matrix(tiny_model, tmp_path):
    out, cache = tmp_path / "results", tmp_path / "cache"
    r = _run("sweep", "--trials", "2", "--tune-trials", "0", "--conditions", "sampling-100", "--world", "test_map",
             "--recognizers", "likelihood,cost,nearest,heading", "--temperature", "likelihood=10",
             "--temperature", "cost=1", "--temperature", "nearest=1", "--temperature", "heading=0.5",
             "--agent", "self", "--agent", "planner:speed=0.4", "--model", str(tiny_model), "--out", str(out),
             "--cache", str(cache), "--max-steps", "80", "--workers", "1", "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr[-3000:]
    planner = json.loads((out / "planner-speed-0.4" / "sweep.json").read_text())
    assert planner["agent_model"] == {"spec": "planner:speed=0.4", "upper_bound": False}
    own = json.loads((out / "self" / "sweep.json").read_text())
    assert own["agent_model"]["upper_bound"] is True
    matrix = json.loads((out / "matrix.json").read_text())
    assert matrix["agents"] == ["self", "planner:speed=0.4"] and matrix["worlds"] == ["test_map"]
    cell = matrix["cells"]["likelihood"]["planner:speed=0.4"]["test_map"]
    summary = planner["results"]["test_map"]["sampling-100"]["likelihood"]
    assert cell["online acc"] == summary["online_accuracy"] and cell["log loss"] == summary["log_loss_online"]
    assert 0.0 <= matrix["success"]["planner:speed=0.4"]["test_map"] <= 1.0
    text = (out / "matrix.md").read_text()
    assert "self (upper bound" in text and "## `cost`" in text
    # the two floors are in the matrix with finite figures, and marked as references
    for name in ("nearest", "heading"):
        for agent in matrix["agents"]:
            assert all(math.isfinite(v) for v in matrix["cells"][name][agent]["test_map"].values())
        assert f"## `{name}` — reference floor: the goal" in text
    assert "`nearest` and `heading` are reference floors" in text
    bad = _run("sweep", "--agent", "astar", "--trials", "1", "--out", str(tmp_path / "x"), "--cache", str(cache))
    assert bad.returncode == 2 and "astar" in bad.stderr


def test_the_evaluation_worlds_are_every_shipped_evaluation_map():
    from gr_drl_ros.evaluation.sweep import expand_worlds

    worlds = expand_worlds(["evaluation"])
    assert worlds[0] == "test_map" and "test_map_dynamic" in worlds and len(worlds) >= 8
    assert all(w.startswith(("test_map", "eval_")) for w in worlds)
    assert len(worlds) % 2 == 0 and all(f"{w}_dynamic" in worlds for w in worlds if not w.endswith("_dynamic"))


def test_trajectories_are_seeded_balanced_and_cached(tiny_model, tmp_path):
    from gr_drl_ros.evaluation.trajectories import balanced_goals, generate, load_or_generate
    from sim_bridge.world_config import load_world

    g = balanced_goals(100, 5, 0)
    assert np.bincount(g, minlength=5).tolist() == [20] * 5
    assert not np.array_equal(g, balanced_goals(100, 5, 1))
    cfg = load_world("test_map_dynamic")
    a = generate(cfg, cfg.goals, str(tiny_model), 2, seed0=7, max_steps=30, workers=1)
    b = generate(cfg, cfg.goals, str(tiny_model), 2, seed0=7, max_steps=30, workers=1)
    for field in ("pose", "ranges", "prev_cmd", "cmd", "offsets", "true_goal", "event"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    tr = a.trial(0)
    n = len(tr["t"])
    assert tr["pose"].shape == (n, 3) and tr["ranges"].shape == (n, 180) and tr["moving"].shape == (n, 4, 2)
    assert np.allclose(tr["t"], np.arange(n) * cfg.dt)
    # the previous command of step k is the command of step k - 1 (zero at the start)
    assert np.allclose(tr["prev_cmd"][0], 0.0) and np.allclose(tr["prev_cmd"][1:], tr["cmd"][:-1])
    c1, path, hit1 = load_or_generate(cfg, cfg.goals, str(tiny_model), 2, tmp_path, seed0=7, max_steps=30, workers=1)
    c2, path2, hit2 = load_or_generate(cfg, cfg.goals, str(tiny_model), 2, tmp_path, seed0=7, max_steps=30, workers=1)
    assert (hit1, hit2) == (False, True) and path == path2
    assert np.array_equal(c1.ranges, c2.ranges) and np.array_equal(c1.pose, a.pose)


def test_matrix_means_take_only_other_agents_on_held_out_maps():
    from gr_drl_ros.evaluation.matrix import HEADLINE, held_out_means, matrix_markdown

    def cell(v):
        return {name: v for name, _, _ in HEADLINE}

    matrix = {"agents": ["self", "planner", "dwa"], "worlds": ["test_map", "eval_a", "eval_a_dynamic"],
              "success": {a: {} for a in ("self", "planner", "dwa")}, "commands": {"self": "c", "planner": "c"},
              "cells": {"likelihood": {"self": {"eval_a": cell(1.0), "eval_a_dynamic": cell(1.0), "test_map": cell(1.0)},
                                       "planner": {"eval_a": cell(0.4), "eval_a_dynamic": cell(0.2), "test_map": cell(0.9)},
                                       "dwa": {"eval_a": cell(0.6), "eval_a_dynamic": cell(0.4), "test_map": cell(0.9)}}}}
    means = held_out_means(matrix)["likelihood"]
    assert means["static"]["online acc"] == pytest.approx(0.5) and means["dynamic"]["log loss"] == pytest.approx(0.3)
    text = matrix_markdown(matrix)
    assert "| `likelihood` | 0.50 / 0.30" in text and text.count("- `c`") == 1
