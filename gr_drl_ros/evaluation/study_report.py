"""The tables of :mod:`gr_drl_ros.evaluation.measures_study`, from its results (or its JSON file).

A result's cells are named by evaluation map, or ``CONDITION/MAP`` when the study ran under
observation conditions; a map whose name ends in ``_dynamic`` has moving obstacles. No rclpy.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from gr_drl_ros.evaluation.conditions import Condition

#: the columns of the main table: (header, cell -> value)
COLUMNS = (("online acc", lambda c: c["online_accuracy"]), ("acc @50 %", lambda c: c["accuracy_at"]["0.5"]),
           ("recognition time s", lambda c: c["recognition_time_s"]["mean"]),
           ("online log loss", lambda c: c["log_loss_online"]), ("final top-1", lambda c: c["top1"]))


def _mean(cells: dict, names: Sequence[str], key) -> float:
    values = [key(cells[n]) for n in names if n in cells]
    return float(np.mean(values)) if values else float("nan")


def _fitted(f: dict) -> str:
    w = f["weight"]
    weight = " & ".join(f"{v:.3g}" for v in w) if isinstance(w, (list, tuple)) else f"{w:g}"
    return f"{f['temperature']:.3g}, {f['beta']:g}, {weight}" + \
        (f", forgetting {f['forgetting']:g}" if f.get("forgetting") else "") + \
        (f", hold {f['hold_below']:g}" if f.get("hold_below") else "") + \
        (f", prior mix {f['prior_mix']:g}" if f.get("prior_mix") else "")


def render(results: dict, scored_names: Sequence[str]) -> str:
    """One row per candidate: its fit and the mean of each column over the static cells and over
    the dynamic cells among ``scored_names``."""
    static = [n for n in scored_names if not n.endswith("_dynamic")]
    dynamic = [n for n in scored_names if n.endswith("_dynamic")]
    lines = ["| candidate | fitted (T, beta, w) | " + " | ".join(f"{h} static / dynamic" for h, _ in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for cand, r in results.items():
        cells = " | ".join(f"{_mean(r['cells'], static, k):.2f} / {_mean(r['cells'], dynamic, k):.2f}"
                           for _, k in COLUMNS)
        lines.append(f"| {cand} | {_fitted(r['fit'])} | {cells} |")
    return "\n".join(lines)


def render_per_map(results: dict, scored_names: Sequence[str]) -> str:
    """Online accuracy / online log loss per candidate and evaluation map."""
    lines = ["| candidate | " + " | ".join(scored_names) + " |", "|---|" + "---|" * len(scored_names)]
    for cand, r in results.items():
        cells = " | ".join(f"{r['cells'][n]['online_accuracy']:.2f} / {r['cells'][n]['log_loss_online']:.2f}"
                           for n in scored_names)
        lines.append(f"| {cand} | {cells} |")
    return "\n".join(lines)


def condition_groups(conditions: Sequence[Condition]) -> dict:
    """``{"noise-free": [names], "noisy": [names]}``: the conditions without noise (full or
    partial observability) and with it (a group without conditions is left out)."""
    groups = {"noise-free": [c.name for c in conditions if c.noise == "none"],
              "noisy": [c.name for c in conditions if c.noise != "none"]}
    return {k: v for k, v in groups.items() if v}


def _cell_names(condition_names: Sequence[str], maps: Sequence[str]) -> list:
    return [f"{c}/{m}" for c in condition_names for m in maps]


def render_groups(results: dict, conditions: Sequence[Condition], maps: Sequence[str]) -> str:
    """The main table over the noise-free conditions, over the noisy ones and over all (pooled)."""
    out = []
    groups = condition_groups(conditions) | {"pooled": [c.name for c in conditions]}
    for label, names in groups.items():
        out.append(f"{label} ({', '.join(names)}):")
        out.append(render(results, _cell_names(names, maps)))
        out.append("")
    return "\n".join(out).rstrip()


def render_forgettings(results: dict, conditions: Sequence[Condition], maps: Sequence[str]) -> str:
    """One row per candidate and forgetting (and hold, when fitted; its own fit there): the
    tuning log loss pooled and per group, and the scored cells' means per group over every map."""
    groups = condition_groups(conditions)
    split = " / ".join(groups)
    cols = [("online acc", COLUMNS[0][1]), ("acc @50 %", COLUMNS[1][1]), ("online log loss", COLUMNS[3][1]),
            ("final top-1", COLUMNS[4][1])]
    lines = [f"| candidate | forgetting | fitted (T, beta, w) | tuning log loss pooled / {split} | "
             + " | ".join(f"{h} {split}" for h, _ in cols) + " |", "|---|---|---|---|" + "---|" * len(cols)]
    for cand, r in results.items():
        for entry in r.get("forgettings", [{"fit": r["fit"], "cells": r["cells"]}]):
            f, cells = entry["fit"], entry["cells"]
            by_condition = f.get("tune_log_loss_by_condition", {})
            tuning = " / ".join([f"{f['tune_log_loss']:.3f}"] + [
                f"{np.mean([by_condition[n] for n in names]):.3f}" if by_condition else "-"
                for names in groups.values()])
            scored = " | ".join(" / ".join(f"{_mean(cells, _cell_names(names, maps), k):.2f}" for names in groups.values())
                                for _, k in cols)
            held = f", hold {f['hold_below']:g}" if f.get("hold_below") else ""
            lines.append(f"| {cand} | {f['forgetting']:g}{held} | {_fitted(f | {'forgetting': 0, 'hold_below': 0})} "
                         f"| {tuning} | {scored} |")
    return "\n".join(lines)


def render_validation(results: dict) -> str:
    """One row per candidate: its fit, the tuning log loss and the validation log loss (the fit's
    on held-out training-family layouts, :func:`gr_drl_ros.evaluation.measures_study.study`)."""
    lines = ["| candidate | fitted (T, beta, w) | tuning log loss | validation log loss |", "|---|---|---|---|"]
    for cand, r in results.items():
        f = r["fit"]
        lines.append(f"| {cand} | {_fitted(f)} | {f['tune_log_loss']:.4f} | {f.get('validation_log_loss', float('nan')):.4f} |")
    return "\n".join(lines)
