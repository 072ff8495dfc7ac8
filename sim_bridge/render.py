"""Pictures of a world: arena, walls, obstacles, robot, laser, goals, trajectory, posterior.

:func:`render_world` writes one PNG (or any format matplotlib knows from the suffix) with the
Agg backend on a private figure, so it works headless and never touches pyplot's global
state. It is pure: no rclpy, no message types; pass plain numbers (a ``World`` or its
``WorldConfig``, a pose tuple, a range array). Its signature is kept stable: the demo, the
evaluator and the docs call it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from sim_bridge.world_config import Goal, WorldConfig

GoalLike = Union[Goal, tuple]  #: a Goal, (name, x, y) or (x, y)


def _goals(goals, cfg: WorldConfig) -> list[tuple[str, float, float]]:
    if goals is None:
        goals = cfg.goals
    out = []
    for i, g in enumerate(goals):
        if isinstance(g, Goal):
            out.append((g.name, g.x, g.y))
        elif len(g) == 3:
            out.append((str(g[0]), float(g[1]), float(g[2])))
        elif len(g) == 2:
            out.append((f"G{i + 1}", float(g[0]), float(g[1])))
        else:
            raise ValueError(f"goals[{i}]: expected a Goal, (name, x, y) or (x, y), got {g!r}")
    return out


def _posterior_of(posterior, names: list[str]) -> Optional[list[float]]:
    if posterior is None:
        return None
    if isinstance(posterior, Mapping):
        return [float(posterior.get(n, 0.0)) for n in names]
    p = [float(v) for v in posterior]
    if len(p) != len(names):
        raise ValueError(f"posterior: {len(p)} values for {len(names)} goals")
    return p


def render_world(cfg_or_world, path: Union[str, Path], *,
                 pose: Optional[Sequence[float]] = None,
                 scan: Optional[Sequence[float]] = None,
                 trajectory: Optional[Sequence[Sequence[float]]] = None,
                 goals: Optional[Sequence[GoalLike]] = None,
                 moving: Optional[Sequence[Sequence[float]]] = None,
                 title: Optional[str] = None,
                 posterior: Union[Mapping[str, float], Sequence[float], None] = None) -> Path:
    """Draw a world and what happens in it to an image file.

    Args:
        cfg_or_world: a :class:`~sim_bridge.world_config.WorldConfig` (its fixed obstacles) or a
            :class:`~sim_bridge.world.World` (its current obstacles, random ones included; its
            pose and moving obstacles are used when ``pose`` / ``moving`` are not given).
        path: output file; the format follows the suffix (``.png``). Parent folders are made.
        pose: the robot (x, y, yaw), drawn as a disc of the robot's radius with a heading line.
        scan: laser ranges over the world's beams (``inf`` = no return), drawn from ``pose``
            as rays (faint to ``range_max`` when nothing was hit) and red hit points.
        trajectory: a sequence of (x, y[, yaw]) drawn as a line from a start marker.
        goals: candidate goals (``Goal``, ``(name, x, y)`` or ``(x, y)``); default the world's.
        moving: moving obstacle centres (N, 2), drawn as discs of the moving radius.
        title: figure title (default: the world's name).
        posterior: probabilities of the goals (a mapping name -> p, or a sequence in goal
            order): each goal is labelled with its p and shaded by it, the argmax outlined.

    Returns:
        The path written.

    Raises:
        ValueError: a goal, the posterior or the scan does not fit the world.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from sim_bridge.world import World

    world = cfg_or_world if isinstance(cfg_or_world, World) else None
    cfg: WorldConfig = world.cfg if world is not None else cfg_or_world
    boxes = list(world.boxes) if world is not None else list(cfg.boxes)
    cylinders = list(world.cylinders) if world is not None else list(cfg.cylinders)
    if world is not None:
        pose = world.pose if pose is None else pose
        moving = world.moving_xy if moving is None else moving

    fig = Figure(figsize=(7.0, 7.0), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    _draw_arena(ax, cfg)
    _draw_obstacles(ax, cfg, boxes, cylinders, moving)
    _draw_goals(ax, cfg, _goals(goals, cfg), posterior)
    if trajectory is not None and len(trajectory):
        line = np.asarray(trajectory, dtype=float)
        ax.plot(line[:, 0], line[:, 1], "-", color="tab:purple", lw=1.5, label="trajectory")
        ax.plot(line[0, 0], line[0, 1], "o", color="tab:purple", ms=4)
    if pose is not None:
        _draw_robot(ax, cfg, pose, scan)

    ax.set_title(title if title is not None else f"world '{cfg.name}'")
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=5, fontsize=8, frameon=False)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


#: thickness of the walls around the arena, as :class:`sim_bridge.world.World` builds them
WALL_THICKNESS = 0.1


def _draw_arena(ax, cfg: WorldConfig) -> None:
    """Axes, the walls around the arena and the start region."""
    from matplotlib.patches import Rectangle

    a, t = cfg.arena, WALL_THICKNESS
    ax.set_aspect("equal")
    ax.set_xlim(a.x_min - 0.4, a.x_max + 0.4)
    ax.set_ylim(a.y_min - 0.4, a.y_max + 0.4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3, alpha=0.5)
    for x0, y0, w, h in ((a.x_min - t, a.y_max, a.x_max - a.x_min + 2 * t, t),
                         (a.x_min - t, a.y_min - t, a.x_max - a.x_min + 2 * t, t),
                         (a.x_max, a.y_min, t, a.y_max - a.y_min),
                         (a.x_min - t, a.y_min, t, a.y_max - a.y_min)):
        ax.add_patch(Rectangle((x0, y0), w, h, color="0.25"))
    if cfg.start_region is not None:
        s = cfg.start_region
        ax.add_patch(Rectangle((s.x_min, s.y_min), s.x_max - s.x_min, s.y_max - s.y_min,
                               fill=False, ls="--", ec="tab:green", lw=1.0, label="start region"))


def _draw_obstacles(ax, cfg: WorldConfig, boxes, cylinders, moving) -> None:
    """Boxes (rotated), cylinders and the moving obstacles' discs."""
    from matplotlib.patches import Circle, Polygon

    for b in boxes:
        c, sn = math.cos(b.yaw), math.sin(b.yaw)
        corners = [(b.x + c * dx - sn * dy, b.y + sn * dx + c * dy)
                   for dx, dy in ((-b.sx / 2, -b.sy / 2), (b.sx / 2, -b.sy / 2),
                                  (b.sx / 2, b.sy / 2), (-b.sx / 2, b.sy / 2))]
        ax.add_patch(Polygon(corners, closed=True, color="0.45"))
    for cy in cylinders:
        ax.add_patch(Circle((cy.x, cy.y), cy.radius, color="0.45"))
    if moving is not None and len(moving):
        for i, (mx, my) in enumerate(np.asarray(moving, dtype=float).reshape(-1, 2)):
            ax.add_patch(Circle((mx, my), cfg.moving.radius, color="tab:orange", alpha=0.85,
                                label="moving obstacle" if i == 0 else None))


def _draw_goals(ax, cfg: WorldConfig, goals: list[tuple[str, float, float]], posterior) -> None:
    """Each goal's tolerance disc, shaded and labelled by its posterior; the argmax outlined."""
    from matplotlib.patches import Circle

    post = _posterior_of(posterior, [g[0] for g in goals])
    best = int(np.argmax(post)) if post else -1
    for i, (name, gx, gy) in enumerate(goals):
        p = post[i] if post else None
        face = (0.12, 0.47, 0.71, 0.15 + 0.85 * p) if p is not None else "tab:blue"
        ax.add_patch(Circle((gx, gy), cfg.goal_tolerance, fc=face, ec="k" if i == best else "tab:blue",
                            lw=2.0 if i == best else 1.0))
        label = name if p is None else f"{name} {p:.2f}"
        ax.annotate(label, (gx, gy), xytext=(6, 6), textcoords="offset points", fontsize=9,
                    fontweight="bold" if i == best else "normal")


def _draw_robot(ax, cfg: WorldConfig, pose: Sequence[float], scan: Optional[Sequence[float]]) -> None:
    """The robot's disc and heading, and its laser rays (faint where nothing was hit) and hits.

    Raises:
        ValueError: the scan has another number of ranges than the world's laser has beams.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    from sim_bridge.geometry import beam_angles

    x, y, yaw = (float(v) for v in pose[:3])
    if scan is not None:
        r = np.asarray(scan, dtype=float)
        ang = beam_angles(cfg.laser)
        if r.shape != ang.shape:
            raise ValueError(f"scan: {r.size} ranges for the world's {ang.size} beams")
        hit = np.isfinite(r)
        reach = np.where(hit, r, cfg.laser.range_max)
        ex, ey = x + reach * np.cos(yaw + ang), y + reach * np.sin(yaw + ang)
        segs = [[(x, y), (ex[k], ey[k])] for k in range(len(r))]
        alpha = np.where(hit, 0.35, 0.08)
        ax.add_collection(LineCollection(segs, colors=[(0.84, 0.15, 0.16, al) for al in alpha], lw=0.4))
        ax.plot(ex[hit], ey[hit], ".", color="tab:red", ms=2.5, label="laser hits")
    radius = cfg.robot.radius
    ax.add_patch(Circle((x, y), radius, fc="tab:green", ec="k", lw=1.0, label="robot"))
    ax.plot([x, x + 1.6 * radius * math.cos(yaw)], [y, y + 1.6 * radius * math.sin(yaw)], "k-", lw=1.5)
