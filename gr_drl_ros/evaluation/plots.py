"""The sweep's plots, from its JSON document alone: accuracy against observability and against
SNR (beside the paper's), posterior curves of a few trials, recognition-time distributions
and accuracy against the fraction of the trajectory seen. No rclpy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gr_drl_ros.evaluation.conditions import NOISES, OBSERVABILITIES, SNRS_DB, percent
from gr_drl_ros.evaluation.paper import PAPER_T12, label, paper_top1, world_columns


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, name: str, files: list) -> None:
    path = out / name
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    files.append(path)


def _top1_axes(ax, title: str, xlabel: str) -> None:
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("top-1 accuracy")
    ax.set_title(title)
    ax.grid(alpha=0.3)


def plot_accuracy_vs_observability(doc: dict, out: Path, files: list) -> None:
    """Top-1 against observability, by sampling and by failure, one row per world."""
    cols, recs, res = world_columns(doc), list(doc["recognizers"]), doc["results"]
    fig, axes = _pyplot().subplots(len(cols), 2, figsize=(10, 3.6 * len(cols)), squeeze=False)
    for row, (k, column) in enumerate(cols):
        for col, mode in enumerate(("sampling", "failure")):
            ax = axes[row][col]
            for rec in recs:
                xs, ys = [], []
                for p in OBSERVABILITIES:
                    cell = res[k].get(f"{mode}-{percent(p)}", {}).get(rec)
                    if cell:
                        xs.append(p * 100), ys.append(cell["top1"])
                if xs:
                    ax.plot(xs, ys, "o-", label=label(rec))
            paper_xs = [p * 100 for p in OBSERVABILITIES if f"{mode}-{percent(p)}" in PAPER_T12]
            ax.plot(paper_xs, [paper_top1(f"{mode}-{percent(p / 100)}", column) for p in paper_xs], "k--",
                    label="paper (top-1 = its prec)")
            ax.set_xscale("log")
            ax.set_xticks([5, 10, 30, 50, 100], ["5", "10", "30", "50", "100"])
            _top1_axes(ax, f"{mode} – {k}", "observability (%)")
    axes[0][0].legend(fontsize=7)
    _save(fig, out, "accuracy_vs_observability.png", files)


def plot_accuracy_vs_snr(doc: dict, out: Path, files: list) -> None:
    """Top-1 against SNR per noise kind at full and 50 % observability (only if the sweep has noise)."""
    cols, recs, res = world_columns(doc), list(doc["recognizers"]), doc["results"]
    if not any("db" in c for w in res.values() for c in w):
        return
    fig, axes = _pyplot().subplots(len(cols), 3, figsize=(13, 3.6 * len(cols)), squeeze=False)
    for row, (k, column) in enumerate(cols):
        for col, noise in enumerate(NOISES):
            ax = axes[row][col]
            for rec_i, rec in enumerate(recs):
                for p, style in ((1.0, "-"), (0.5, ":")):
                    xs, ys = [], []
                    for snr in SNRS_DB:
                        cell = res[k].get(f"{noise}-{int(snr)}db-{percent(p)}", {}).get(rec)
                        if cell:
                            xs.append(snr), ys.append(cell["top1"])
                    if xs:
                        ax.plot(xs, ys, "o" + style, color=f"C{rec_i}", label=f"{label(rec)} {percent(p)}%")
            for p, style in ((1.0, "-"), (0.5, ":")):
                ax.plot(SNRS_DB, [paper_top1(f"{noise}-{int(snr)}db-{percent(p)}", column) for snr in SNRS_DB],
                        "k" + style, alpha=0.6, label=f"paper {percent(p)}%")
            _top1_axes(ax, f"{noise} – {k}", "SNR (dB)")
    axes[0][0].legend(fontsize=6)
    _save(fig, out, "accuracy_vs_snr.png", files)


def plot_posteriors(doc: dict, out: Path, files: list) -> None:
    """The posterior curves the sweep kept, one file per world: trials by row, recognisers by column."""
    recs = list(doc["recognizers"])
    for k, _ in world_columns(doc):
        curves = doc["curves"].get(k)
        if not curves:
            continue
        trials = sorted(curves, key=int)
        fig, axes = _pyplot().subplots(len(trials), len(recs), figsize=(3.3 * len(recs), 2.4 * len(trials)),
                                       squeeze=False)
        goal_names = [g[0] for g in doc["worlds"][k]["goals"]]
        for row, trial in enumerate(trials):
            for col, rec in enumerate(recs):
                ax = axes[row][col]
                curve = curves[trial][rec]
                posteriors = np.asarray(curve["p"])
                for g in range(posteriors.shape[1] if posteriors.size else 0):
                    ax.plot(curve["t"], posteriors[:, g], label=goal_names[g])
                ax.set_ylim(-0.02, 1.02)
                if row == 0:
                    ax.set_title(label(rec), fontsize=8)
                if col == 0:
                    ax.set_ylabel(f"trial {trial}")
                if row == len(trials) - 1:
                    ax.set_xlabel("t (s)")
        axes[0][0].legend(fontsize=6)
        _save(fig, out, f"posteriors_{k}.png", files)


def plot_full_observability(doc: dict, out: Path, files: list) -> None:
    """Recognition-time distributions and accuracy against the fraction seen, at full observability."""
    cols, recs, res = world_columns(doc), list(doc["recognizers"]), doc["results"]
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(cols), figsize=(5 * len(cols), 3.6), squeeze=False)
    fig2, axes2 = plt.subplots(1, len(cols), figsize=(5 * len(cols), 3.6), squeeze=False)
    for col, (k, _) in enumerate(cols):
        clean = next((c for c in ("sampling-100", "failure-100") if c in res[k]), None)
        if clean is None:
            continue
        data = [[v for v in res[k][clean][rec]["recognition_times"] if v is not None] for rec in recs]
        ax = axes[0][col]
        ax.boxplot([d if d else [np.nan] for d in data], showmeans=True)
        ax.set_xticks(range(1, len(recs) + 1), [r for r in recs], fontsize=8)
        ax.set_ylabel("recognition time (s)")
        ax.set_title(f"full observability – {k}")
        ax.grid(alpha=0.3)
        ax2 = axes2[0][col]
        for rec in recs:
            cell = res[k][clean][rec]
            ax2.plot(cell["fractions"], cell["accuracy_vs_fraction"], "o-", label=label(rec))
        ax2.set_ylim(0, 1.02)
        ax2.set_xlabel("fraction of the trajectory seen")
        ax2.set_ylabel("accuracy")
        ax2.set_title(f"full observability – {k}")
        ax2.grid(alpha=0.3)
    axes2[0][0].legend(fontsize=7)
    _save(fig, out, "recognition_time.png", files)
    _save(fig2, out, "accuracy_vs_fraction.png", files)


def render_plots(doc: dict, out: Path) -> list[Path]:
    """Every plot of a sweep document into ``out``; returns the files written."""
    files: list[Path] = []
    plot_accuracy_vs_observability(doc, out, files)
    plot_accuracy_vs_snr(doc, out, files)
    plot_posteriors(doc, out, files)
    plot_full_observability(doc, out, files)
    return files
