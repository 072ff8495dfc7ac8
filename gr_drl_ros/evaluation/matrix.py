"""The honest protocol's headline: observed robots x held-out maps.

``evaluate sweep --agent self --agent planner --agent dwa ...`` runs one sweep per observed
robot of the agent zoo (:mod:`gr_drl_ros.evaluation.agents`), each into ``<out>/<agent>/``
with its own tables, and then this module writes ``<out>/matrix.md`` and ``<out>/matrix.json``:
for every recogniser, the headline metrics of :mod:`gr_drl_ros.core.metrics` at full
observability per agent and map — online accuracy (mean over 10 %, ..., 100 % of each
drive), accuracy at 50 %, the censored recognition time, online log loss and final top-1 —
plus every agent's own success rate. ``self`` (the recogniser's own policy) is marked as the
upper bound it is, the reference recognisers ``nearest`` and ``heading`` as the floors they are.
No rclpy.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

from gr_drl_ros.evaluation.conditions import CLEAN_CONDITIONS
from gr_drl_ros.evaluation.paper import REFERENCE_NOTES, references_note


HEADLINE = (("online acc", lambda s: s["online_accuracy"], "{:.2f}"),
            ("acc @50 %", lambda s: s["accuracy_at"].get("0.5", float("nan")), "{:.2f}"),
            ("recognition s", lambda s: s["recognition_time_s"]["mean"], "{:.1f}"),
            ("log loss", lambda s: s["log_loss_online"], "{:.2f}"),
            ("final top-1", lambda s: s["top1"], "{:.2f}"))


def agent_slug(spec: str) -> str:
    """A folder name for an agent spec (``td3:models/x.pt`` -> ``td3-models-x.pt``)."""
    return "".join(c if c.isalnum() or c in "._" else "-" for c in spec).strip("-") or "agent"


def _clean(results: dict) -> dict:
    return next((results[c] for c in CLEAN_CONDITIONS if c in results), {})


def matrix_document(docs: Sequence[tuple[str, dict]]) -> dict:
    """``{"agents": [...], "worlds": [...], "success": {agent: {world: rate}},
    "cells": {recogniser: {agent: {world: {metric: value}}}}}`` from (agent spec, sweep document) pairs."""
    agents = [a for a, _ in docs]
    worlds = list(docs[0][1]["worlds"]) if docs else []
    cells: dict = {}
    success: dict = {}
    for agent, doc in docs:
        success[agent] = {}
        for world, info in doc["worlds"].items():
            events = info["navigation"].get("events", {})
            success[agent][world] = events.get("goal", 0) / max(1, doc["trials"])
            for recognizer, summary in _clean(doc["results"][world]).items():
                row = cells.setdefault(recognizer, {}).setdefault(agent, {})
                row[world] = {name: float(get(summary)) for name, get, _ in HEADLINE}
    return {"agents": agents, "worlds": worlds, "success": success, "cells": cells,
            "commands": {a: d["command"] for a, d in docs}}


def _label(agent: str) -> str:
    return f"{agent} (upper bound: the recogniser's own policy)" if agent == "self" else agent


def _recognizer_name(recognizer: str) -> str:
    return f"`{recognizer}` (reference)" if recognizer in REFERENCE_NOTES else f"`{recognizer}`"


def held_out_means(matrix: dict) -> dict:
    """``{recogniser: {"static"|"dynamic": {metric: mean}}}`` over the agents other than ``self``
    on the ``eval_*`` maps (the layouts no policy was trained or selected on)."""
    others = [a for a in matrix["agents"] if a != "self"]
    out: dict = {}
    for recognizer, by_agent in matrix["cells"].items():
        for kind in ("static", "dynamic"):
            worlds = [w for w in matrix["worlds"] if w.startswith("eval_") and w.endswith("_dynamic") == (kind == "dynamic")]
            cells = [by_agent[a][w] for a in others for w in worlds if w in by_agent.get(a, {})]
            if cells:
                out.setdefault(recognizer, {})[kind] = {name: sum(c[name] for c in cells) / len(cells)
                                                        for name, _, _ in HEADLINE}
    return out


def _means_table(matrix: dict) -> list[str]:
    means = held_out_means(matrix)
    if not means:
        return []
    lines = ["\n## Robots the recogniser was not trained as, on held-out maps\n",
             "Mean over the agents other than `self` and the `eval_*` maps, static / dynamic.\n",
             "| recogniser | " + " | ".join(name for name, _, _ in HEADLINE) + " |",
             "|---|" + "---|" * len(HEADLINE)]
    for recognizer, kinds in means.items():
        cells = [" / ".join(fmt.format(kinds[k][name]) for k in ("static", "dynamic") if k in kinds)
                 for name, _, fmt in HEADLINE]
        lines.append(f"| {_recognizer_name(recognizer)} | " + " | ".join(cells) + " |")
    return lines


def matrix_markdown(matrix: dict) -> str:
    """The matrix as markdown: one table of success rates, one table per recogniser."""
    worlds = matrix["worlds"]
    lines = ["# Observed robots x held-out maps\n",
             "Full observability, no noise. Each cell: " + ", ".join(n for n, _, _ in HEADLINE)
             + ". Recognition time is censored (unrecognised trials count at their end; a tie is not "
               "right; recognised = right at three consecutive updates and to the end). `self` is the "
               "recogniser's own policy: an upper bound, not a test. "
             + references_note(matrix["cells"]) + "\n",
             "## Success of each observed robot (fraction of trials that reached the goal)\n",
             "| agent | " + " | ".join(worlds) + " |", "|---|" + "---|" * len(worlds)]
    for agent in matrix["agents"]:
        lines.append(f"| {_label(agent)} | " + " | ".join(f"{matrix['success'][agent].get(w, 0):.2f}"
                                                     for w in worlds) + " |")
    lines += _means_table(matrix)
    for recognizer, by_agent in matrix["cells"].items():
        floor = f" — reference floor: {REFERENCE_NOTES[recognizer]}" if recognizer in REFERENCE_NOTES else ""
        lines += [f"\n## `{recognizer}`{floor}\n", "| agent | " + " | ".join(worlds) + " |", "|---|" + "---|" * len(worlds)]
        for agent in matrix["agents"]:
            row = by_agent.get(agent, {})
            cells = [" / ".join(fmt.format(row[w][name]) for name, _, fmt in HEADLINE) if w in row else "-"
                     for w in worlds]
            lines.append(f"| {_label(agent)} | " + " | ".join(cells) + " |")
    lines.append("\nCommands:\n")
    lines += [f"- `{cmd}`" for cmd in dict.fromkeys(matrix["commands"].values())]
    return "\n".join(lines) + "\n"


def write_matrix(docs: Sequence[tuple[str, dict]], out: Path) -> list[Path]:
    """Write ``matrix.json`` and ``matrix.md`` into ``out``; returns their paths."""
    matrix = matrix_document(docs)
    out.mkdir(parents=True, exist_ok=True)
    (out / "matrix.json").write_text(json.dumps(matrix, indent=1))
    (out / "matrix.md").write_text(matrix_markdown(matrix))
    return [out / "matrix.json", out / "matrix.md"]
