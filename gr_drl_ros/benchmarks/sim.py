"""``benchmark sim``: simulator control steps per second with the full laser.

One control step is what ``sim_node`` and the training environment do per control period:
``World.step(v, omega)`` (moving obstacles, kinematics, collision check) followed by
``World.scan()`` (all the world's beams, 180 on the shipped worlds). Episode resets are not
timed. The time is split into ``--rounds`` rounds of whole episodes; the figure is the best
round's wall-clock steps per second of one process on one core (as ``timeit`` reports the
least disturbed run on a shared machine), beside the mean over all rounds and the CPU time per
step of the best round. No rclpy.

    benchmark sim [--seconds 6] [--rounds 6] [--world test_map --world test_map_dynamic] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Optional

from sim_bridge.world import World
from sim_bridge.world_config import WorldConfigError, load_world

DEFAULT_WORLDS = ("test_map", "test_map_dynamic")
EPISODE_STEPS = 100  #: steps between (untimed) resets


def measure(world_name: str, seconds: float, seed: int = 0, rounds: int = 6, laser_threads: int = 1) -> dict:
    """Step and scan a world for about ``seconds`` of wall time in ``rounds`` rounds.

    Returns:
        ``{"world", "beams", "moving", "laser_threads", "steps", "wall_s", "steps_per_s" (best round),
        "mean_steps_per_s", "cpu_us_per_step" (best round), "rounds"}``.
    """
    cfg = load_world(world_name)
    world = World(cfg, seed=seed, block_on_collision=True, laser_threads=laser_threads)
    per_round = seconds / rounds
    results, episode = [], 0  # (steps, wall, cpu) per round
    try:
        for _ in range(rounds):
            steps, wall, cpu = 0, 0.0, 0.0
            while wall < per_round:
                world.reset(seed=seed + episode)
                episode += 1
                w0, c0 = time.perf_counter(), time.process_time()
                for k in range(EPISODE_STEPS):
                    # a wandering drive: forward with a slowly changing turn rate
                    world.step(0.4, 0.8 * math.sin(0.05 * k + episode))
                    world.scan()
                wall += time.perf_counter() - w0
                cpu += time.process_time() - c0
                steps += EPISODE_STEPS
            results.append((steps, wall, cpu))
        moving = len(world.moving_xy)
    finally:
        world.close()
    best = max(results, key=lambda r: r[0] / r[1])
    steps = sum(r[0] for r in results)
    wall = sum(r[1] for r in results)
    return {"world": cfg.name, "beams": cfg.laser.beams, "moving": moving, "laser_threads": laser_threads,
            "steps": steps,
            "wall_s": round(wall, 3), "steps_per_s": round(best[0] / best[1], 1),
            "mean_steps_per_s": round(steps / wall, 1),
            "cpu_us_per_step": round(1e6 * best[2] / best[0], 1), "rounds": rounds}


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point of ``benchmark sim``; returns the exit code."""
    ap = argparse.ArgumentParser(prog="benchmark sim", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=6.0, help="timed wall seconds per world (default 6)")
    ap.add_argument("--rounds", type=int, default=6, help="rounds per world; the best is reported (default 6)")
    ap.add_argument("--world", action="append", default=None,
                    help="world name or YAML path (repeatable; default: test_map and test_map_dynamic)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    ap.add_argument("--laser-threads", type=int, action="append", default=None,
                    help="threads for the ray casting, 0 = all cores (repeatable; default: 1 as in "
                         "training, and 0 as sim_node runs)")
    ap.add_argument("--json", action="store_true", help="print one JSON line per world")
    args = ap.parse_args(argv)
    if not args.seconds > 0:
        ap.error(f"--seconds must be > 0, got {args.seconds}")
    if args.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {args.rounds}")
    runs = [(name, t) for name in (args.world or DEFAULT_WORLDS) for t in (args.laser_threads or (1, 0))]
    for name, threads in runs:
        try:
            r = measure(name, args.seconds, args.seed, args.rounds, threads)
        except WorldConfigError as e:
            print(f"benchmark sim: {e}")
            return 2
        if args.json:
            print(json.dumps({"benchmark": "sim", **r}), flush=True)
        else:
            lt = "all cores" if threads == 0 else f"{threads} thread{'s' if threads > 1 else ''}"
            print(f"sim {r['world']:<18} {r['beams']} beams, {r['moving']} moving, laser on {lt}: "
                  f"{r['steps_per_s']:6.0f} control steps/s best of {r['rounds']} rounds "
                  f"(mean {r['mean_steps_per_s']:.0f}; {r['cpu_us_per_step']:.0f} us CPU/step; "
                  f"{r['steps']} steps in {r['wall_s']:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
