"""The benchmark commands run end to end and print well-formed figures (the figures
themselves are measurements, reported in the README, not asserted here). Pure tests: the
recogniser and offline benchmarks need no ROS graph."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from gr_drl_ros.paths import SOURCE_ROOT


def _run(*args: str) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(SOURCE_ROOT)}
    p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", *args, "--json"], capture_output=True,
                       text=True, timeout=300, env=env, cwd=SOURCE_ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    return [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_benchmark_offline_reads_and_recognises_a_shipped_bag(precision):
    rows = {r["benchmark"]: r for r in _run("offline", "--observations", "3000", "--rounds", "1",
                                            "--precision", precision)}
    assert set(rows) == {"offline_read", "offline_recognise", "offline_end_to_end", "offline_large_bag"}
    assert rows["offline_read"]["bag"] == "static_G3" and rows["offline_read"]["observations"] > 100
    assert rows["offline_recognise"]["observations"] >= 3000
    assert all(r["obs_per_s"] > 0 for r in rows.values())
    assert rows["offline_recognise"]["target_obs_per_s"] == 50_000
    large = rows["offline_large_bag"]  # the bag's messages repeated to >= 3000 observations, read back
    assert large["bag"] == "static_G3 x 15" and large["messages"] == 15 * rows["offline_read"]["messages"]
    assert large["observations"] >= 3000 and 0 < large["read_share"] < 1 and large["target_obs_per_s"] == 50_000
    assert rows["offline_recognise"]["precision"] == large["precision"] == precision


def test_benchmark_recognizer_times_every_measure_clean_and_noisy():
    rows = _run("recognizer", "--updates", "30")
    updates = [r for r in rows if r["benchmark"] == "recognizer_update"]
    offline = [r for r in rows if r["benchmark"] == "recognizer_offline"]
    from gr_drl_ros.core.recognizer import MEASURES

    assert {(r["goals"], r["measure"]) for r in updates if not r["scan_noise_m"]} == {
        (g, m) for g in (5, 100) for m in (*MEASURES, "cost_fmm")}
    assert [r["measure"] for r in updates if r["scan_noise_m"]] == ["likelihood"]
    assert all(0 < r["p50_ms"] <= r["p99_ms"] <= r["max_ms"] for r in updates)
    assert len(offline) == len(MEASURES) + 1 and all(r["obs_per_s"] > 0 for r in offline)


LOAD_FIELDS = {"rate_hz", "duration_s", "sent", "sent_hz", "delivered", "delivered_fraction", "p50_ms", "p99_ms",
               "max_ms", "cpu_percent", "rss_start_mb", "rss_end_mb", "load_avg_1min"}


def test_benchmark_e2e_load_curve_prints_a_row_per_rate(ros):
    """Smoke test of ``benchmark e2e --load-curve`` (2 rates, 1 s each) against a real
    recognizer_node in the test's domain: the rows and their fields, not the figures."""
    p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", "e2e", "--load-curve", "--rates", "20,40",
                        "--duration", "1", "--domain-id", str(ros.domain_id), "--json"],
                       capture_output=True, text=True, timeout=240, cwd=SOURCE_ROOT,
                       env={**ros.env, "PYTHONPATH": str(SOURCE_ROOT)})
    assert p.returncode == 0, p.stdout + p.stderr
    rows = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    assert [r["rate_hz"] for r in rows] == [20, 40]
    for r in rows:
        assert r["benchmark"] == "e2e_load" and LOAD_FIELDS <= set(r), r
        assert 0.0 <= r["delivered_fraction"] <= 1.0 and r["delivered"] <= r["sent"] == round(r["rate_hz"]), r
        assert r["cpu_percent"] >= 0 and r["rss_start_mb"] > 0 and r["rss_end_mb"] > 0, r
        if r["delivered"]:
            assert 0 < r["p50_ms"] <= r["p99_ms"] <= r["max_ms"], r


def test_benchmark_e2e_echo_times_the_ros_path_alone(ros):
    """``benchmark e2e --echo`` (a few steps): the relay answers every step with an estimate of
    that step's stamp, so a latency row comes back with nothing lost."""
    p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", "e2e", "--echo", "--steps", "20",
                        "--domain-id", str(ros.domain_id), "--json"],
                       capture_output=True, text=True, timeout=240, cwd=SOURCE_ROOT,
                       env={**ros.env, "PYTHONPATH": str(SOURCE_ROOT)})
    assert p.returncode == 0, p.stdout + p.stderr
    rows = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == 1 and rows[0]["measure"] == "echo (no recogniser)" and rows[0]["model"] is None, rows
    assert rows[0]["steps"] == 20 and rows[0]["lost"] == 0 and 0 < rows[0]["p50_ms"] <= rows[0]["p99_ms"], rows


def test_benchmark_recognizer_prepared_and_idle_rows():
    """``benchmark recognizer --idle-ms``: every update row says its pause, and the default's
    prepared rows are there (their preparation was used at every timed update, or the command
    fails); a bad pause is refused."""
    rows = [r for r in _run("recognizer", "--updates", "5", "--idle-ms", "2") if r["benchmark"] == "recognizer_update"]
    assert rows and all(r["idle_ms"] == 2.0 for r in rows if r["measure"] != "cost_fmm")
    assert {r["goals"] for r in rows if r.get("prepared")} == {5, 100}
    p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", "recognizer", "--idle-ms", "-1"],
                       capture_output=True, text=True, timeout=60, cwd=SOURCE_ROOT,
                       env={**os.environ, "PYTHONPATH": str(SOURCE_ROOT)})
    assert p.returncode == 2 and "--idle-ms" in p.stderr, p.stderr


def test_benchmark_e2e_refuses_bad_load_curve_flags():
    for flags in (["--rates", "50,nan"], ["--rates", "0"], ["--rates", "x"], ["--duration", "inf"],
                  ["--duration", "-1"], ["--domain-id", "233"], ["--steps", "0"]):
        p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", "e2e", "--load-curve", *flags],
                           capture_output=True, text=True, timeout=60, cwd=SOURCE_ROOT,
                           env={**os.environ, "PYTHONPATH": str(SOURCE_ROOT)})
        assert p.returncode == 2, (flags, p.stdout, p.stderr)
        assert flags[0] in p.stderr and "Traceback" not in p.stderr, (flags, p.stderr)


def test_benchmark_sb3_trains_both_trainers_with_one_selection_rule(tmp_path):
    """A tiny ``benchmark sb3``: both trainers run the same steps and seed, are validated at the
    same steps, keep their best row, and are scored on every held-out map."""
    from gr_drl_ros.benchmarks.sb3 import HELDOUT_WORLDS, _select

    env = {**os.environ, "PYTHONPATH": str(SOURCE_ROOT)}
    out = tmp_path / "sb3"
    p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", "sb3", "--steps", "600", "--seeds", "3",
                        "--eval-every", "300", "--eval-episodes", "2", "--heldout-episodes", "1", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, env=env, cwd=SOURCE_ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "| 3 |" in p.stdout and "ours validation (step)" in p.stdout
    doc = json.loads((out / "results.json").read_text())
    assert {r["trainer"] for r in doc["results"]} == {"ours", "sb3"}
    for r in doc["results"]:
        assert r["seed"] == 3 and [int(c["step"]) for c in r["curve"]] == [300, 600]
        assert r["selected"] == _select(r["curve"])
        assert set(r["heldout"]) == set(HELDOUT_WORLDS) and all(0 <= v <= 1 for v in r["heldout"].values())
    assert (out / "ours_seed3" / "best.pt").is_file() and (out / "sb3_seed3" / "best_sb3.zip").is_file()
    assert (out / "curves.png").stat().st_size > 0
    assert len((out / "curves.csv").read_text().splitlines()) == 1 + 2 * 2  # header, two rows per trainer


def test_benchmark_sb3_refuses_bad_flags():
    env = {**os.environ, "PYTHONPATH": str(SOURCE_ROOT)}
    for args, needle in ((["--trainers", "ours,rllib"], "--trainers takes ours, sb3"), (["--steps", "0"], "--steps")):
        p = subprocess.run([sys.executable, "-m", "gr_drl_ros.benchmarks.cli", "sb3", *args], capture_output=True,
                           text=True, timeout=120, env=env, cwd=SOURCE_ROOT)
        assert p.returncode == 2 and needle in p.stderr, p.stderr
