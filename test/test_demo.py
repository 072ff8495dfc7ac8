"""The live demo (``demo``, the README's main job): helpers, and the real thing end to end."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros.demo import PosteriorLog, format_line, pick_goal, summarise

REPO = Path(__file__).resolve().parents[1]
DEMO = Path(sys.executable).parent / "demo"
NAMES = ["G1", "G2", "G3", "G4", "G5"]


def test_true_goal_is_seeded_or_chosen():
    draws = {pick_goal(NAMES, None, s) for s in range(40)}
    assert draws == set(NAMES)
    assert pick_goal(NAMES, None, 7) == pick_goal(NAMES, None, 7)
    assert pick_goal(NAMES, "G4", 7) == "G4"
    with pytest.raises(ValueError, match="'G9' is not a goal"):
        pick_goal(NAMES, "G9", 0)


def test_live_line_marks_the_argmax():
    line = format_line(12.34, NAMES, [0.02, 0.05, 0.88, 0.03, 0.02], "G3")
    assert line == "t= 12.3s  G1 0.02 | G2 0.05 | G3 0.88* | G4 0.03 | G5 0.02   true=G3"


def test_posterior_log_csv_and_recognition_time(tmp_path):
    log = PosteriorLog()
    post = [[0.3, 0.4, 0.3], [0.2, 0.3, 0.5], [0.6, 0.2, 0.2], [0.1, 0.1, 0.8], [0.1, 0.1, 0.8],
            [0.05, 0.05, 0.9]]
    for k, p in enumerate(post):
        log.add(0.1 * (k + 1), ["A", "B", "C"], p)
    log.write_csv(tmp_path / "p.csv", "C")
    rows = list(csv.DictReader(open(tmp_path / "p.csv")))
    assert [r["best"] for r in rows] == ["B", "C", "A", "C", "C", "C"]
    assert all(r["true"] == "C" for r in rows)
    s = summarise(log, "C", reached=True, duration_s=1.2)
    assert s.final_name == "C" and s.final_p == pytest.approx(0.9)
    assert s.recognition_s == pytest.approx(0.6)  # updates 4, 5, 6 are the first 3 right in a row
    assert s.recognition_frac == pytest.approx(0.5)
    assert s.convergence_s == pytest.approx(0.4)  # right from update 4 on
    assert "final estimate C (p=0.90), correct" in s.line()


def _run_demo(tmp_path, *args, timeout=400):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    return subprocess.run([str(DEMO), *args], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_demo_end_to_end(tmp_path):
    out = tmp_path / "demo"
    r = _run_demo(tmp_path, "--out", str(out), "--goal", "G3", "--seed", "1", "--timeout", "45")
    msg = f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert r.returncode == 0, msg
    assert "record_bag did not shut down cleanly" not in r.stderr, msg
    assert "true=G3" in r.stdout, msg
    assert "summary: true goal G3" in r.stdout.splitlines()[-1], msg

    png = (out / "demo.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    rows = list(csv.DictReader(open(out / "posteriors.csv")))
    assert len(rows) >= 20, msg
    assert list(rows[0].keys()) == ["t", *NAMES, "best", "true"]
    p = np.array([[float(row[n]) for n in NAMES] for row in rows])
    t = np.array([float(row["t"]) for row in rows])
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    np.testing.assert_allclose(p.sum(1), 1.0, atol=1e-5)
    assert np.all(np.diff(t) >= -1e-9)  # observation times in order
    # the simulation starts only once the recogniser's inputs are matched: it hears the drive
    # from its first control steps (before that wait it sometimes joined 1-4 s in)
    assert t[0] < 1.0, msg
    assert all(row["true"] == "G3" for row in rows)
    # best is the argmax of the full-precision posterior; the CSV rounds to 6 decimals, so a
    # near-tie (early, nearly uniform estimates) may round to equal values: best is one of them
    assert all(pi[NAMES.index(row["best"])] >= pi.max() - 1e-6 for row, pi in zip(rows, p))

    # the bag was closed properly (metadata written) and the children's logs are kept
    assert (out / "bag" / "metadata.yaml").is_file(), msg
    for name in ("sim_node", "navigator_node", "recognizer_node", "record_bag"):
        assert (out / "logs" / f"{name}.log").is_file()


def test_demo_reports_a_child_that_dies(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a model" * 100)
    r = _run_demo(tmp_path, "--out", str(tmp_path / "d"), "--model", str(bad), "--no-record", "--timeout", "60")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "exited with code 2" in r.stderr
    assert "is not a readable checkpoint" in r.stderr  # the tail of the dead child's log


def test_demo_rejects_an_unknown_goal(tmp_path):
    r = _run_demo(tmp_path, "--out", str(tmp_path / "d"), "--goal", "G9", timeout=120)
    assert r.returncode == 2
    assert "demo: error: --goal 'G9' is not a goal of this world" in r.stderr


def test_demo_with_a_noisy_observer(tmp_path):
    """The recogniser's observation filters from the demo's command line: it runs through, says
    how the recogniser observes, and the recogniser (seeing 10 dB laser noise) filters its scans."""
    out = tmp_path / "noisy"
    r = _run_demo(tmp_path, "--out", str(out), "--goal", "G2", "--seed", "2", "--timeout", "45", "--no-record",
                  "--noise", "gaussian", "--snr-db", "10")
    msg = f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert r.returncode == 0, msg
    assert "demo: observer: gaussian noise at 10 dB, observability 1 (sampling)" in r.stdout, msg
    assert "summary: true goal G2" in r.stdout.splitlines()[-1], msg
    log = (out / "logs" / "recognizer_node.log").read_text()
    assert "noise gaussian" in log and "looks noisy" in log, log[-3000:]
    assert not (out / "bag").exists()


def test_demo_with_another_agent_driving(tmp_path):
    """--agent-model: the navigator drives with another checkpoint, the recogniser keeps the
    shipped model and takes --temperature/--forgetting; the drive is recognised."""
    out = tmp_path / "other"
    agent = REPO / "models" / "gr_drl_td3_seed1.pt"
    r = _run_demo(tmp_path, "--out", str(out), "--goal", "G3", "--seed", "11", "--timeout", "45", "--no-record",
                  "--agent-model", str(agent), "--temperature", "12.5", "--forgetting", "0.5")
    msg = f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert r.returncode == 0, msg
    assert f"the robot drives with {agent}" in r.stdout, msg
    assert "summary: true goal G3" in r.stdout.splitlines()[-1], msg
    nav = (out / "logs" / "navigator_node.log").read_text()
    rec = (out / "logs" / "recognizer_node.log").read_text()
    assert f"model {agent}" in nav, nav[-2000:]
    assert "gr_drl_td3.pt" in rec and "seed1" not in rec, rec[-2000:]
    assert "measure maxutil, temperature 12.5, forgetting 0.5;" in rec, rec[-2000:]


def test_demo_with_a_grid_planner_driving(tmp_path):
    """--agent planner: the navigator drives with the evaluation's grid planner (no policy
    loaded), the recogniser decides it is not its own actor, and the drive is recognised."""
    out = tmp_path / "planner"
    r = _run_demo(tmp_path, "--out", str(out), "--goal", "G2", "--seed", "3", "--timeout", "60", "--no-record",
                  "--agent", "planner")
    msg = f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert r.returncode == 0, msg
    assert "the robot drives with the zoo agent planner" in r.stdout, msg
    assert "summary: true goal G2 (reached" in r.stdout.splitlines()[-1], msg
    nav = (out / "logs" / "navigator_node.log").read_text()
    rec = (out / "logs" / "recognizer_node.log").read_text()
    assert "agent planner (seed 0)" in nav and "model " not in nav, nav[-2000:]
    assert "is not this model's own actor" in rec, rec[-2000:]


def test_demo_rejects_bad_filter_settings(tmp_path):
    r = _run_demo(tmp_path, "--out", str(tmp_path / "d"), "--observability", "1.5", timeout=120)
    assert r.returncode == 2 and "demo: error: --observability: got 1.5; allowed: a finite number in (0, 1]" in r.stderr
    r = _run_demo(tmp_path, "--out", str(tmp_path / "d"), "--score-floor", "-1", timeout=120)
    assert r.returncode == 2 and "demo: error: --score-floor: got -1.0; allowed: a finite number in [0, 1e6]" in r.stderr
    r = _run_demo(tmp_path, "--out", str(tmp_path / "d"), "--agent", "self", timeout=120)
    assert r.returncode == 2 and "--agent: agent 'self': the navigator drives with one of planner" in r.stderr
    r = _run_demo(tmp_path, "--out", str(tmp_path / "d"), "--agent", "dwa", "--agent-model", "x.pt", timeout=120)
    assert r.returncode == 2 and "--agent and --agent-model both say" in r.stderr
