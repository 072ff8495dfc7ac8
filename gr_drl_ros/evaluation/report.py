"""The reports of a sweep: markdown tables shaped like the paper's Tables 1-4 (``tables.md``),
the headline tables (``summary.md``), a few lines for the terminal, and the plots
(:mod:`gr_drl_ros.evaluation.plots`), all rendered from the sweep's JSON document alone, so
``evaluate report sweep.json`` renders them again. No rclpy.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.evaluation.conditions import CLEAN_CONDITIONS, is_noise_condition
from gr_drl_ros.evaluation.paper import PAPER_T12, PAPER_TIME, label, references_note, world_columns

#: the sweep's metrics of Tables 1-2, and the paper's metric each is printed beside (its "prec"
#: is its top-1 accuracy, design section 5)
_T12_METRICS = (("acc_ovr", "acc"), ("top1", "prec"), ("precision", "prec"), ("recall", "rec"), ("f1", "f1"))


def fmt(x, digits: int = 2) -> str:
    """A number for a table ("–" for a missing or non-finite one)."""
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def _cell(doc: dict, world: str, condition: str, recognizer: str) -> Optional[dict]:
    return doc["results"].get(world, {}).get(condition, {}).get(recognizer)


def _mean_time(summary: Optional[dict]) -> Optional[float]:
    return None if summary is None else summary["recognition_time_s"]["mean"]


def _field(summary: Optional[dict], *keys):
    for k in keys:
        if summary is None:
            return None
        summary = summary[k]
    return summary


def _clean_summary(doc: dict, world: str, recognizer: str) -> Optional[dict]:
    """A recogniser's summary at full observability (the first clean condition of the sweep)."""
    res = doc["results"][world]
    return next((res[c][recognizer] for c in CLEAN_CONDITIONS if c in res), None)


# ---- tables.md -------------------------------------------------------------------------------


def _tables_header(doc: dict) -> list[str]:
    cols = world_columns(doc)
    worlds = " / ".join(f"{doc['worlds'][k]['label']} = `{k}`" for k, _ in cols)
    agent = doc.get("agent_model")
    if agent and "bags" in agent:
        agent_note = (f" The observed robots are {agent['bags']} recorded bags (`evaluate sweep --bags`), one trial "
                      "each, whatever drove them.")
    elif agent and "spec" in agent:
        agent_note = (f" The observed robot is the zoo's `{agent['spec']}`"
                      + (" (the recogniser's own policy: an upper bound, not a test)." if agent.get("upper_bound")
                         else ", not the recogniser's policy."))
    elif agent:
        agent_note = f" The observed agent is another model: `{agent['path']}` (sha256 {agent['sha256'][:12]})."
    else:
        agent_note = " The observed agent is the recogniser's own policy: an upper bound, not a test."
    model = doc["model"]
    return ["# Sweep tables\n", f"Command: `{doc['command']}`  ",
            f"Model: `{model['path']}` (mtime {model['mtime']}, sha256 {model['sha256'][:12]}), {doc['trials']} trials "
            f"per world ({worlds}).{agent_note} Cells read **paper / ours**; the paper's numbers are for its own map "
            "and model. \"acc\" is one-vs-rest accuracy (= 1 - 2(1 - top-1)/G), \"top-1\" is our top-1 accuracy "
            "(the paper's \"prec\" column is its top-1, see design section 5); prec/rec/F1 are macro averages. "
            + references_note(doc["recognizers"]) + "\n"]


def _accuracy_tables(doc: dict, recognizer: str, conditions: Sequence[str]) -> list[str]:
    """Tables 1 (observability) and 2 (noise) of one recogniser."""
    cols = world_columns(doc)
    header = " | ".join(f"{m} {doc['worlds'][k]['label'][0].upper()}"
                        for m in ("acc", "top-1 (paper prec)", "prec", "rec", "F1") for k, _ in cols)
    lines = []
    for title, noisy in (("Table 1: partial observability", False), ("Table 2: noise", True)):
        rows = [c for c in conditions if is_noise_condition(c) == noisy]
        if not rows:
            continue
        lines.append(f"\n### {title}\n\n| condition | {header} |\n|---|" + "---|" * (5 * len(cols)))
        for c in rows:
            paper = PAPER_T12.get(c)
            cells = []
            for ours_key, paper_key in _T12_METRICS:
                for k, column in cols:
                    ours = _field(_cell(doc, k, c, recognizer), ours_key)
                    theirs = None if paper is None else getattr(paper, paper_key)[column]
                    cells.append(f"{fmt(theirs)} / **{fmt(ours)}**" if theirs is not None else f"**{fmt(ours)}**")
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return lines


def _time_tables(doc: dict, recognizer: str, conditions: Sequence[str]) -> list[str]:
    """Tables 3 (sampling) and 4 (Gaussian noise): recognition time of one recogniser."""
    cols = world_columns(doc)
    lines = []
    for title, prefix in (("Table 3: recognition time, sampling", "sampling"),
                          ("Table 4: recognition time, Gaussian noise", "gaussian")):
        rows = [c for c in conditions if c.startswith(prefix)]
        if not rows:
            continue
        header = " | ".join(f"{m} {doc['worlds'][k]['label'][0].upper()}"
                            for m in ("acc", "time (s)", "fraction", "recognised") for k, _ in cols)
        lines.append(f"\n### {title}\n\n| condition | {header} |\n|---|" + "---|" * (4 * len(cols)))
        for c in rows:
            paper, paper_time = PAPER_T12.get(c), PAPER_TIME.get(c)
            summaries = [(_cell(doc, k, c, recognizer), column) for k, column in cols]
            cells = [(f"{fmt(paper.acc[j])} / " if paper else "") + f"**{fmt(_field(s, 'acc_ovr'))}**"
                     for s, j in summaries]
            cells += [(f"{fmt(paper_time[j])} / " if paper_time else "") + f"**{fmt(_mean_time(s))}**"
                      for s, j in summaries]
            cells += [f"**{fmt(_field(s, 'recognition_fraction', 'mean'))}**" for s, _ in summaries]
            cells += [fmt(_field(s, "recognition_time_s", "rate")) for s, _ in summaries]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return lines


def _side_by_side(doc: dict, recognizers: Sequence[str], conditions: Sequence[str]) -> list[str]:
    lines = ["\n## Recognisers side by side\n\ntop-1 final / online accuracy (mean over 10%..100% of the trajectory) / "
             "recognition time s (fraction) / convergence fraction / online log loss / online Brier\n"]
    for k, _ in world_columns(doc):
        lines.append(f"\n### {k} ({doc['worlds'][k]['label']})\n\n| condition | "
                     + " | ".join(label(r) for r in recognizers) + " |\n|---|" + "---|" * len(recognizers))
        for c in conditions:
            cells = []
            for rec in recognizers:
                r = _cell(doc, k, c, rec)
                if r is None:
                    cells.append("–")
                    continue
                cells.append(f"{fmt(r['top1'])} / {fmt(r['online_accuracy'])} / {fmt(_mean_time(r), 1)} "
                             f"({fmt(r['recognition_fraction']['mean'])}) / {fmt(r['convergence_fraction']['mean'])} / "
                             f"{fmt(r['log_loss_online'])} / {fmt(r['brier_online'])}")
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return lines


def render_tables(doc: dict) -> str:
    """Markdown tables shaped like the paper's Tables 1-4 (paper / ours), one set per recogniser,
    then a side-by-side comparison of the recognisers."""
    recognizers = list(doc["recognizers"])
    conditions = [c["name"] for c in doc["conditions"]]
    lines = _tables_header(doc)
    for rec in recognizers:
        lines.append(f"\n## {label(rec)} (T = {fmt(doc['recognizers'][rec]['temperature'], 4)})\n")
        lines += _accuracy_tables(doc, rec, conditions)
        lines += _time_tables(doc, rec, conditions)
    lines += _side_by_side(doc, recognizers, conditions)
    return "\n".join(lines) + "\n"


# ---- summary.md and the terminal ---------------------------------------------------------------


def _summary_clean(doc: dict) -> list[str]:
    lines = ["| recogniser | world | top-1 | acc (1-vs-rest) | macro F1 | online acc | recognition time s (fraction, rate) "
             "| convergence fraction | online log loss | online Brier |", "|---|---|---|---|---|---|---|---|---|---|"]
    for rec in doc["recognizers"]:
        for k, _ in world_columns(doc):
            clean = _clean_summary(doc, k, rec)
            if clean is None:
                continue
            rt = clean["recognition_time_s"]
            lines.append(f"| {label(rec)} | {doc['worlds'][k]['label']} | {fmt(clean['top1'])} | "
                         f"{fmt(clean['acc_ovr'])} | {fmt(clean['f1'])} | {fmt(clean['online_accuracy'])} | "
                         f"{fmt(rt['mean'], 1)} ({fmt(clean['recognition_fraction']['mean'])}, {fmt(rt['rate'])}) | "
                         f"{fmt(clean['convergence_fraction']['mean'])} | {fmt(clean['log_loss_online'])} | "
                         f"{fmt(clean['brier_online'])} |")
    return lines


def _summary_worst_and_noise(doc: dict) -> list[str]:
    lines = ["| recogniser | world | worst top-1 (condition) | cells < 0.80 | mean top-1, noise | "
             "mean rec. time s, noise | mean online log loss, noise | mean online Brier, noise |",
             "|---|---|---|---|---|---|---|---|"]
    for rec in doc["recognizers"]:
        for k, _ in world_columns(doc):
            cells = {c: v[rec] for c, v in doc["results"][k].items() if rec in v}
            if not cells:
                continue
            worst = min(cells, key=lambda c: cells[c]["top1"])
            low = sum(1 for v in cells.values() if v["top1"] < 0.8)
            noisy = [v for c, v in cells.items() if is_noise_condition(c)]

            def mean(*keys):
                values = [x for x in (_field(v, *keys) for v in noisy) if x is not None]
                return float(np.mean(values)) if values else None

            lines.append(f"| {label(rec)} | {doc['worlds'][k]['label']} | {fmt(cells[worst]['top1'])} ({worst}) | "
                         f"{low} of {len(cells)} | {fmt(mean('top1'))} | {fmt(mean('recognition_time_s', 'mean'), 1)} | "
                         f"{fmt(mean('log_loss_online'))} | {fmt(mean('brier_online'))} |")
    return lines


def render_summary(doc: dict) -> str:
    """The headline tables of ``docs/results.md``: every recogniser at full observability,
    its worst cell, and its averages under noise."""
    return "\n".join(_summary_clean(doc) + [""] + _summary_worst_and_noise(doc)) + "\n"


def headline(doc: dict) -> str:
    """A few lines: top-1 at full observability, the worst cell, recognition time, calibration."""
    out = []
    for k, _ in world_columns(doc):
        out.append(f"{k} ({doc['worlds'][k]['label']}): navigation {doc['worlds'][k]['navigation']['events']}")
        for rec in doc["recognizers"]:
            res = doc["results"][k]
            clean = next((res[c][rec] for c in res if c in CLEAN_CONDITIONS), None)
            worst = min(((res[c][rec]["top1"], c) for c in res), default=(None, None))
            line = f"  {rec:10s}"
            if clean:
                line += (f" top-1 {fmt(clean['top1'], 3)} acc {fmt(clean['acc_ovr'], 3)}"
                         f" online {fmt(clean['online_accuracy'], 3)}"
                         f" rec.time {fmt(_mean_time(clean), 2)} s ({fmt(clean['recognition_fraction']['mean'])})"
                         f" logloss {fmt(clean['log_loss_online'], 3)} brier {fmt(clean['brier_online'], 3)};")
            line += f" worst top-1 {fmt(worst[0], 3)} ({worst[1]})"
            out.append(line)
    return "\n".join(out)


# ---- files -----------------------------------------------------------------------------------


def read_sweep_document(path: Path) -> dict:
    """A sweep's JSON document.

    Raises:
        ValueError: the file is unreadable or not a sweep document (naming the file).
    """
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable sweep JSON ({e})") from None
    if not isinstance(doc, dict) or "results" not in doc or "worlds" not in doc:
        raise ValueError(f"{path}: not a sweep JSON (no 'results'/'worlds')")
    return doc


def write_reports(doc: dict, out: Path, plots: bool, wrote: Sequence[Path] = ()) -> None:
    """Tables, summary and (``plots``) the PNGs of a sweep document into ``out``; prints the
    headline and what was written (``wrote``: files the caller wrote before)."""
    (out / "tables.md").write_text(render_tables(doc))
    (out / "summary.md").write_text(render_summary(doc))
    if plots:
        from gr_drl_ros.evaluation.plots import render_plots

        render_plots(doc, out)
    print(headline(doc))
    files = ", ".join(str(p) for p in [*wrote, out / "tables.md", out / "summary.md"])
    print(f"wrote {files}" + (f" and plots in {out}" if plots else ""))
