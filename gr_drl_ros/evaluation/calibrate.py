"""Fitting the recogniser's temperature to recorded runs of the robot it will watch:
``evaluate calibrate BAG [BAG ...]`` (no ROS graph).

    evaluate calibrate BAG [BAG ...] [--model PT] [--measure M] [--sigma S] [--critic-head H]
                           [--score-floor F] [--scan-denoise MODE] [--namespace NS] [--world W]
                           [--tolerance NATS] [--json]

The default temperature was fitted on drives of the recogniser's own policy; for a robot
driven by anything else it is overconfident (docs/results.md, "Another agent"). Given a few
bags of that robot, each with its true goal (``true_goal``, as ``record_bag`` records the demo
graph), this runs the recogniser core over every bag exactly as ``evaluate bag`` does (the
node's bookkeeping, one batched scoring pass), keeps the running scores, and scores each
temperature of a grid by the online log loss: ``-log p(true goal)`` at 10 %, 20 %, ..., 100 %
of each bag's final run (the objective ``evaluate sweep`` tunes on, computed and chosen by
:mod:`gr_drl_ros.evaluation.tuning`). The chosen temperature is the *largest* whose loss is
within ``--tolerance`` (0.01 nats per point) of the lowest: when the recogniser is right on
every bag the loss only falls as the temperature does, and the lowest of the grid would make it
certain of everything, mistakes included. It prints the grid,
the choice and the ``ros2 param set`` lines that install it. The temperature changes no
argmax, so accuracy is not at stake; only how much the posterior can be trusted.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.evaluation import tuning
from gr_drl_ros.evaluation.tuning import GridLoss, fraction_indices, grid_losses, temperature_grid

#: log loss (nats per point) above the lowest that a larger temperature may cost
DEFAULT_TOLERANCE = 0.01


def fit_points(ev) -> tuple[np.ndarray, int]:
    """The running scores a bag's evaluation scores the temperatures on.

    Args:
        ev: a :class:`gr_drl_ros.evaluation.bag.BagEvaluation` with its true goal known.
    Returns:
        (running scores at the fractions :data:`gr_drl_ros.core.metrics.FRACTIONS` of the final run
        (F, G), the true goal's index among the final goal set).
    Raises:
        ValueError: the bag has no true goal, or it is not among the final goal set.
    """
    if ev.true_goal_id is None:
        raise ValueError("no true goal in the bag (a true_goal message matching a candidate goal): "
                         "calibration needs to know where the robot was going")
    rows = np.flatnonzero(ev.segment == ev.segment[-1])
    ids = list(ev.goal_ids[rows[-1]])
    t = ev.t[rows] - ev.t[rows[0]]
    at = fraction_indices(t, float(t[-1])).clip(0)
    scores = np.stack([ev.scores[rows[i]] for i in at])
    return scores, ids.index(ev.true_goal_id)


def fit_to_points(points: Sequence[tuple[np.ndarray, int]], grid: Sequence[float],
                    prior: Optional[Sequence[float]] = None, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """Online log loss and Brier score of every temperature of ``grid`` over the fit points of
    one or more bags (from :func:`fit_points`), and the choice of
    :func:`gr_drl_ros.evaluation.tuning.fit_temperature`: the largest temperature whose log loss
    is within ``tolerance`` of the lowest.

    Returns:
        ``{"temperature": chosen T, "log_loss": its loss, "brier": its Brier score,
        "lowest": [T, loss] of the lowest loss, "n": points, "grid": [[T, log loss, Brier], ...]}``.
    Raises:
        ValueError: no fit points, or a bad grid or tolerance (see the tuning function).
    """
    from gr_drl_ros.core.recognizer import _log_prior, softmax_posterior

    if not points:
        raise ValueError("no fit points")
    total = GridLoss.zeros(len(grid))
    for scores, true_goal in points:
        log_prior = _log_prior(prior, scores.shape[1])
        total = total + grid_losses(grid, lambda T, s=scores, lp=log_prior: softmax_posterior(s, T, lp), true_goal)
    fit = tuning.fit_temperature(grid, total.mean_log_loss(), tolerance=tolerance)
    briers = total.brier_sum / total.n
    rows = [[T, loss, float(brier)] for T, loss, brier in zip(fit.grid, fit.losses, briers)]
    return {"temperature": fit.temperature, "log_loss": fit.log_loss, "brier": rows[fit.index][2],
            "lowest": list(fit.lowest), "n": total.n, "grid": rows}


#: recognizer_node parameters that ``evaluate calibrate`` takes as flags of the same name (the
#: scoring settings the temperature is fitted at), in the order its ``ros2 param set`` lines print them
CALIBRATE_FLAGS = ("measure", "forgetting", "sigma", "critic_head", "scan_denoise", "score_floor", "hold_below",
                   "distance_weight", "advantage_weight")


def build_parser() -> tuple:
    """The parser and its recogniser flags (made from recognizer_node's parameter table, so they
    have the node's defaults and accept what the node accepts; check them with ``flags.check``)."""
    from gr_drl_ros.nodes.params import Flags
    from gr_drl_ros.nodes.recognizer_params import SPEC

    ap = argparse.ArgumentParser(prog="evaluate calibrate",
                                 description="Fit the recogniser's temperature to recorded runs of the observed robot.")
    ap.add_argument("bags", nargs="+", help="bag directories (metadata.yaml + .mcap) or .mcap files, each with "
                    "its true goal")
    ap.add_argument("--model", default=None, help="TD3 checkpoint (default: the shipped model)")
    flags = Flags(ap)
    for name in CALIBRATE_FLAGS:
        flags.add(SPEC[name])
    ap.add_argument("--namespace", default="", help="robot namespace of the topics (/robot1)")
    ap.add_argument("--world", default=None,
                    help="world whose goals the recogniser started with (default: test_map_dynamic, as the node)")
    ap.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                    help="log loss (nats per point) above the lowest that a larger temperature may cost")
    ap.add_argument("--json", action="store_true", help="print one JSON line with the fit")
    return ap, flags


def _read_bags(args: argparse.Namespace, config, policy) -> tuple[list, list]:
    """(fit points, a record per bag) of every bag, warnings on stderr.

    Raises:
        ValueError: naming the bag whose evaluation or fit points failed.
    """
    from gr_drl_ros.evaluation import bag as bag_eval

    points, per_bag = [], []
    for bag in args.bags:
        try:
            data = bag_eval.read_bag_data(bag, args.namespace)
            world_goals, world_ids = bag_eval.node_goals(args.world, data)
            ev = bag_eval.evaluate_data(data, policy, config, None, world_goals, world_ids)
            scores, true_goal = fit_points(ev)
        except ValueError as e:
            raise ValueError(f"bag '{bag}': {e}") from None
        for problem in ev.problems:
            print(f"evaluate calibrate: warning: bag '{bag}': {problem}", file=sys.stderr)
        points.append((scores, true_goal))
        per_bag.append({"bag": str(bag), "true_goal": ev.true_goal_id, "final": ev.final_id,
                        "observations": int(len(ev.t))})
    return points, per_bag


def _print_fit(args: argparse.Namespace, config, fit: dict, per_bag: list) -> None:
    """The grid, the choice and the ``ros2 param set`` lines that install it."""
    from gr_drl_ros.core.recognizer import RecognizerConfig

    right = sum(b["final"] == b["true_goal"] for b in per_bag)
    print(f"calibrate: {len(per_bag)} bags, {sum(b['observations'] for b in per_bag)} observations, "
          f"final answer right in {right}; measure {args.measure}"
          + (f", score_floor {config.floor:g}" if config.floor else ""))
    print("temperature  online log loss  Brier   (at 10 %, 20 %, ..., 100 % of each run)")
    for T, log_loss, brier in fit["grid"]:
        mark = "  <- chosen" if T == fit["temperature"] else ("  <- lowest" if T == fit["lowest"][0] else "")
        print(f"{T:11.4g}  {log_loss:15.3f}  {brier:6.3f}{mark}")
    T = fit["temperature"]
    print(f"temperature: {T:.4g} (online log loss {fit['log_loss']:.3f}, Brier {fit['brier']:.3f}, {fit['n']} points; "
          f"the largest within {args.tolerance:g} of the lowest, {fit['lowest'][1]:.3f} at {fit['lowest'][0]:.4g})")
    defaults = RecognizerConfig()
    params = [(name, getattr(config, name)) for name in CALIBRATE_FLAGS
              if getattr(config, name) != getattr(defaults, name)] + [("temperature", T)]
    print("install it on a running recognizer_node:")
    for name, value in params:
        print(f"  ros2 param set /recognizer_node {name} {value:.4g}" if isinstance(value, float)
              else f"  ros2 param set /recognizer_node {name} {value}")
    if T in (fit["grid"][0][0], fit["grid"][-1][0]):
        print("  (at the end of the grid: the data push the temperature further; more or other bags may help)")


def main(argv: Optional[list[str]] = None) -> int:
    """``evaluate calibrate ...``: returns 0 on success, 2 on a bad bag / bad arguments."""
    import torch

    from gr_drl_ros import paths
    from gr_drl_ros.bags import io as bag_io
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.core.td3 import ModelLoadError, load_policy

    # one torch thread, as recognizer_node and evaluate bag run the networks: the scores are then
    # the same from run to run (several threads on a loaded machine sum in varying order)
    torch.set_num_threads(1)
    ap, flags = build_parser()
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if not (np.isfinite(args.tolerance) and args.tolerance >= 0):
        print(f"evaluate calibrate: --tolerance {args.tolerance} must be >= 0", file=sys.stderr)
        return 2
    try:
        flags.check(args)
        config = RecognizerConfig(**{name: getattr(args, name) for name in CALIBRATE_FLAGS})
        policy = load_policy(args.model or paths.default_model())
        points, per_bag = _read_bags(args, config, policy)
    except (bag_io.BagError, ValueError, ModelLoadError, FileNotFoundError) as e:
        print(f"evaluate calibrate: {e}", file=sys.stderr)
        return 2
    fit = fit_to_points(points, temperature_grid(args.measure), tolerance=args.tolerance)
    if args.json:
        print(json.dumps({"measure": args.measure, "forgetting": config.forgetting, "sigma": args.sigma,
                          "score_floor": config.floor,
                          "bags": per_bag, **fit}))
    else:
        _print_fit(args, config, fit, per_bag)
    return 0


if __name__ == "__main__":
    sys.exit(main())
