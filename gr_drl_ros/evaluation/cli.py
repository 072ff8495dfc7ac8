"""``evaluate``: offline evaluation of the recognisers (paper section 5, design section 5).

    evaluate sweep [--trials 100] [--world test_map --world test_map_dynamic] [--goals X,Y;X,Y;...]
                   [--conditions all|observability|noise|NAME,...] [--recognizers maxutil,...,cost,nearest,heading]
                   [--model PT] [--out docs/results] [--cache out/eval_cache] [--workers N] [--ray auto|ADDRESS|local]
    evaluate sweep --bags DIR --world W ...   recorded runs as the trials (:mod:`gr_drl_ros.evaluation.bag_sweep`)
    evaluate report SWEEP_JSON [--out DIR] [--no-plots]   tables, summary and plots again from a sweep's JSON
    evaluate bag BAG ...        offline recognition of a recorded bag (:mod:`gr_drl_ros.evaluation.bag`)
    evaluate calibrate BAG ...  fit the temperature to recorded bags (:mod:`gr_drl_ros.evaluation.calibrate`)
    evaluate bound [--agent SPEC ...]   what an observer that knows the robot can know, on the matrix's metrics
                                (:mod:`gr_drl_ros.evaluation.bound`)

This module parses the command line and dispatches; the sweep is
:mod:`gr_drl_ros.evaluation.sweep` (its stages: :mod:`~gr_drl_ros.evaluation.conditions`,
:mod:`~gr_drl_ros.evaluation.trajectories`, :mod:`~gr_drl_ros.evaluation.tuning`,
:mod:`~gr_drl_ros.evaluation.jobs`), the reports :mod:`gr_drl_ros.evaluation.report` and
:mod:`gr_drl_ros.evaluation.plots`. No rclpy.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from pathlib import Path
from typing import Optional, Sequence

from gr_drl_ros.evaluation.jobs import RECOGNIZERS


def build_parser() -> tuple:
    """The ``evaluate`` parser and the sweep's recogniser flags (check them with ``flags.check``)."""
    from gr_drl_ros.nodes.params import Flags
    from gr_drl_ros.nodes.recognizer_params import SPEC

    p = argparse.ArgumentParser(prog="evaluate", description="Offline evaluation of the goal recognisers.")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sweep", help="the paper's Tables 1-4 on our world, beside the baselines")
    s.add_argument("--trials", type=int, default=100, help="seeded trials per world (default 100)")
    s.add_argument("--world", action="append", help="world name or YAML file (repeatable; default: "
                   "test_map and test_map_dynamic; 'evaluation': every shipped evaluation map, static and dynamic)")
    s.add_argument("--goals", help="candidate goals 'x,y;x,y;...' or 'name:x,y;...' (default: the world's)")
    s.add_argument("--conditions", default="all", help="all | observability | noise | comma list of names")
    s.add_argument("--recognizers", default=",".join(RECOGNIZERS), help=f"comma list of {', '.join(RECOGNIZERS)}")
    s.add_argument("--model", help="the recogniser's checkpoint (default: the shipped model)")
    s.add_argument("--agent-model", help="checkpoint of the observed agent that drives the trials (default: "
                   "--model, the paper's setting: the observer knows the agent's policy)")
    s.add_argument("--agent", action="append", metavar="NAME[:key=value,...]",
                   help="observed robot of the agent zoo driving the trials: self, td3:PATH, planner, dwa, teleop "
                   "(repeatable: one sweep per agent into OUT/<agent>/ and the agents x maps matrix OUT/matrix.md)")
    s.add_argument("--bags", action="append", metavar="PATH",
                   help="recorded runs instead of simulated trials: a bag or a directory of bags (repeatable), "
                   "each with its true goal (true_goal topic); one --world names the map they were recorded on "
                   "(gr_drl_ros.evaluation.bag_sweep)")
    s.add_argument("--temperature", action="append", metavar="NAME=T",
                   help="fix a recogniser's temperature instead of tuning it (repeatable)")
    # the recogniser's flags from recognizer_node's table: its defaults, its refusals
    flags = Flags(s)
    flags.add(SPEC["critic_head"], default=None,
              help="critic head of the GR_DRL measures (default: the recogniser's)")
    flags.add(SPEC["scan_denoise"], default=None,
              help=f"laser denoising of the GR_DRL measures (default: the recogniser's, {SPEC['scan_denoise'].default})")
    flags.add(SPEC["score_floor"], metavar="F",
              help="soft floor -F on each observation's likelihood and advantage score (0: off)")
    s.add_argument("--tune-on", choices=("model", "agent"), default="model",
                   help="who drives the tuning trials: the recogniser's model (default) or the --agent-model")
    s.add_argument("--tune-trials", type=int, default=30, help="tuning trials per world for the temperatures (0: none)")
    s.add_argument("--seed", type=int, default=0, help="trial i uses seed SEED + i")
    s.add_argument("--max-steps", type=int, default=500, help="step cap per trial")
    s.add_argument("--out", default="docs/results", help="output directory")
    s.add_argument("--cache", default="out/eval_cache", help="trajectory cache directory")
    s.add_argument("--workers", type=int, default=0, help="processes (default: every core)")
    s.add_argument("--ray", metavar="auto|ADDRESS|local", default="",
                   help="run the jobs on a Ray cluster (auto: the one this machine joined; HOST:PORT; local: a "
                   "private instance on this machine) instead of the local process pool (see docs/evaluation.md)")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    rp = sub.add_parser("report", help="re-render tables, summary and plots from a sweep JSON")
    rp.add_argument("json", help="a sweep.json written by 'evaluate sweep'")
    rp.add_argument("--out", help="output directory (default: the JSON's directory)")
    rp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    sub.add_parser("bag", help="offline recognition over a recorded bag (see 'evaluate bag -h')", add_help=False)
    sub.add_parser("calibrate", help="fit the temperature to recorded bags of the observed robot "
                   "(see 'evaluate calibrate -h')", add_help=False)
    sub.add_parser("bound", help="how early and how surely an observer that knows the robot can be right "
                   "(see 'evaluate bound -h')", add_help=False)
    return p, flags


def sweep_options(args: argparse.Namespace, argv: Sequence[str]):
    """The :class:`~gr_drl_ros.evaluation.sweep.SweepOptions` of parsed ``evaluate sweep`` flags.

    Raises:
        ValueError: a bad condition, recogniser, temperature or count (naming it).
    """
    from gr_drl_ros.evaluation.conditions import parse_conditions
    from gr_drl_ros.evaluation.sweep import (DEFAULT_WORLDS, SweepOptions, expand_worlds, parse_recognizers,
                                             parse_temperatures)

    return SweepOptions(
        command="evaluate " + " ".join(shlex.quote(a) for a in argv),
        conditions=tuple(parse_conditions(args.conditions)), recognizers=parse_recognizers(args.recognizers),
        trials=args.trials, worlds=expand_worlds(args.world or DEFAULT_WORLDS), goals=args.goals, model=args.model,
        agent_model=args.agent_model, fixed_temperatures=parse_temperatures(args.temperature or []),
        critic_head=args.critic_head, scan_denoise=args.scan_denoise, score_floor=args.score_floor,
        tune_on=args.tune_on, tune_trials=args.tune_trials, seed=args.seed, max_steps=args.max_steps,
        out=args.out, cache=args.cache, workers=args.workers, ray=args.ray, plots=not args.no_plots, quiet=args.quiet)


def run_report(args: argparse.Namespace) -> int:
    """``evaluate report sweep.json``: tables.md, summary.md (and plots) again from the JSON."""
    from gr_drl_ros.evaluation.report import read_sweep_document, write_reports

    src = Path(args.json)
    doc = read_sweep_document(src)
    out = Path(args.out) if args.out else src.parent
    out.mkdir(parents=True, exist_ok=True)
    write_reports(doc, out, not args.no_plots)
    return 0


def main(argv: Optional[list[str]] = None) -> int:
    """The ``evaluate`` executable: returns 0 on success, 2 on bad arguments or inputs."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "bag":
        from gr_drl_ros.evaluation import bag as bag_eval

        return bag_eval.main(argv[1:])
    if argv and argv[0] == "calibrate":
        from gr_drl_ros.evaluation import calibrate

        return calibrate.main(argv[1:])
    if argv and argv[0] == "bound":
        from gr_drl_ros.evaluation import bound

        return bound.main(argv[1:])
    parser, flags = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from gr_drl_ros.core.td3 import ModelLoadError
    from gr_drl_ros.evaluation.ray_pool import RayClusterError
    from sim_bridge.world_config import WorldConfigError

    try:
        if args.cmd == "report":
            return run_report(args)
        from gr_drl_ros.evaluation.sweep import run_agents, run_sweep

        flags.check(args)
        options = sweep_options(args, argv)
        if args.bags:
            from gr_drl_ros.evaluation.bag_sweep import run_bag_sweep

            run_bag_sweep(options, args.bags)
        elif args.agent:
            run_agents(options, args.agent)
        else:
            run_sweep(options)
        return 0
    except (ValueError, FileNotFoundError, ModelLoadError, WorldConfigError, RayClusterError) as e:
        print(f"evaluate {args.cmd}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
