"""The shared temperature fit of ``evaluate sweep`` and ``evaluate calibrate``
(:mod:`gr_drl_ros.evaluation.tuning`): the selection rules and the objective on hand-made
points with known answers; the condition grammar; the import direction of evaluation/."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros.core.metrics import FRACTIONS
from gr_drl_ros.core.recognizer import softmax_posterior
from gr_drl_ros.evaluation import calibrate
from gr_drl_ros.evaluation.conditions import condition_from_name, parse_conditions, parse_goals
from gr_drl_ros.evaluation.tuning import GridLoss, fit_temperature, fraction_indices, grid_losses

GRID = [0.1, 1.0, 10.0, 100.0]
EVALUATION = Path(__file__).resolve().parents[1] / "gr_drl_ros" / "evaluation"


def test_no_tolerance_takes_the_lowest_loss_and_the_smallest_temperature_on_ties():
    fit = fit_temperature(GRID, [0.9, 0.2, 0.5, 0.7])
    assert (fit.temperature, fit.log_loss, fit.index, fit.lowest) == (1.0, 0.2, 1, (1.0, 0.2))
    tie = fit_temperature(GRID, [0.9, 0.2, 0.2, 0.7])
    assert tie.temperature == 1.0


def test_a_tolerance_takes_the_largest_temperature_within_it_of_the_lowest():
    losses = [0.10, 0.105, 0.115, 0.5]
    assert fit_temperature(GRID, losses, tolerance=0.01).temperature == 1.0  # 0.105 is within, 0.115 is not
    assert fit_temperature(GRID, losses, tolerance=0.02).temperature == 10.0
    assert fit_temperature(GRID, losses, tolerance=0.004).temperature == 0.1
    assert fit_temperature(GRID, losses, tolerance=1.0).temperature == 100.0
    # tolerance 0 differs from no tolerance only on ties: then it takes the largest
    assert fit_temperature(GRID, [0.3, 0.1, 0.1, 0.2], tolerance=0.0).temperature == 10.0
    fit = fit_temperature(GRID, losses, tolerance=0.01)
    assert fit.lowest == (0.1, 0.10) and fit.log_loss == 0.105


@pytest.mark.parametrize("grid,losses,tolerance,needle", [
    ([], [], None, "empty"),
    ([1.0, 2.0], [0.1], None, "1 losses for a grid of 2"),
    ([2.0, 1.0], [0.1, 0.2], None, "strictly ascending"),
    ([1.0, 2.0], [0.1, math.nan], None, "NaN"),
    ([1.0, 2.0], [0.1, 0.2], -0.1, "tolerance"),
])
def test_bad_fit_input_is_refused_by_name(grid, losses, tolerance, needle):
    with pytest.raises(ValueError, match=needle):
        fit_temperature(grid, losses, tolerance)


def test_grid_losses_are_the_summed_log_loss_and_brier_of_each_temperature():
    # two goals, the true one ahead by 1 score unit at every fit point
    scores = np.tile([1.0, 0.0], (len(FRACTIONS), 1))
    uniform = np.full(2, -math.log(2))
    loss = grid_losses(GRID, lambda T: softmax_posterior(scores, T, uniform), 0)
    assert loss.n == len(FRACTIONS)
    for k, T in enumerate(GRID):
        p_true = 1.0 / (1.0 + math.exp(-1.0 / T))
        assert loss.log_loss_sum[k] == pytest.approx(-math.log(p_true) * len(FRACTIONS))
        assert loss.brier_sum[k] == pytest.approx(2 * (1 - p_true) ** 2 * len(FRACTIONS))
    both = loss + loss
    assert both.n == 2 * loss.n and np.allclose(both.mean_log_loss(), loss.mean_log_loss())
    assert np.all(np.diff(loss.mean_log_loss()) > 0)  # always right: colder is better
    assert GridLoss.zeros(3).mean_log_loss().tolist() == [0.0, 0.0, 0.0]


def test_fraction_indices_take_the_last_sample_at_or_before_each_fraction():
    t = np.arange(11) * 1.0  # 0 .. 10 s
    assert fraction_indices(t, 10.0).tolist() == [round(f * 10) for f in FRACTIONS]
    assert fraction_indices(np.array([5.0]), 10.0).tolist()[:4] == [-1, -1, -1, -1]


def test_calibrate_and_the_sweep_share_the_fit():
    """A right-everywhere bag: calibrate's tolerance rule keeps the posterior warmer than the
    sweep's lowest-loss rule on the same points."""
    scores = np.tile([0.0, -20.0, -20.0], (10, 1))
    fit = calibrate.fit_to_points([(scores, 0)], np.logspace(-2, 3, 11), tolerance=0.01)
    lowest_rule = fit_temperature([row[0] for row in fit["grid"]], [row[1] for row in fit["grid"]])
    assert lowest_rule.temperature == fit["lowest"][0] < fit["temperature"]
    with pytest.raises(ValueError, match="no fit points"):
        calibrate.fit_to_points([], GRID)


def test_condition_names_round_trip_and_bad_ones_are_refused():
    c = condition_from_name("laplace-20db-50-scan+cmd")
    assert (c.mode, c.observability, c.noise, c.snr_db, c.channels) == ("sampling", 0.5, "laplace", 20.0,
                                                                        ("scan", "cmd"))
    assert condition_from_name("failure-100").is_clean and condition_from_name("sampling-100").key == ("clean",)
    assert len(parse_conditions("all")) == 28 and len(parse_conditions("observability,sampling-5")) == 10
    for bad in ("sampling-0", "sampling-101", "gaussian-10db-50-wheel", "foo"):
        with pytest.raises(ValueError, match=f"unknown condition '{bad}'"):
            condition_from_name(bad)
    assert [g.name for g in parse_goals("1,2;B:3,4")] == ["G1", "B"]
    with pytest.raises(ValueError, match="goal 2"):
        parse_goals("1,2;inf,3")


def _evaluation_imports(path: Path) -> set:
    """The evaluation modules a module imports (at any depth of the file)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "gr_drl_ros.evaluation":
                found |= {a.name for a in node.names}
            elif node.module.startswith("gr_drl_ros.evaluation."):
                found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[2] for a in node.names if a.name.startswith("gr_drl_ros.evaluation.")}
    return found


def test_the_evaluation_modules_import_each_other_without_a_cycle():
    graph = {p.stem: _evaluation_imports(p) - {p.stem} for p in EVALUATION.glob("*.py")}
    state: dict = {}

    def visit(module, trail):
        if state.get(module) == "done":
            return
        assert state.get(module) != "open", f"import cycle: {' -> '.join(trail + [module])}"
        state[module] = "open"
        for dep in graph.get(module, ()):
            visit(dep, trail + [module])
        state[module] = "done"

    for module in graph:
        visit(module, [])
    assert "tuning" in graph["calibrate"] and "cli" not in graph["calibrate"]
