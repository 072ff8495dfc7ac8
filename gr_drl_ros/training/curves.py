"""``python -m gr_drl_ros.training.curves RUNS --out PREFIX``: the learning curves of a
multi-seed run side by side, and its collapse rate.

Reads ``RUNS/seed*/log.csv`` (written by :func:`gr_drl_ros.training.train.train`), writes
``PREFIX.csv`` (one row per seed and evaluation) and ``PREFIX.png`` (evaluation success of
every seed against environment steps), and prints per seed the evaluation success at each
step, the wall time, and whether the seed collapsed: no evaluation success at its last two
evaluations (the failure of issue 12: standing still and turning, 0.000 at 20k and 30k).
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
from pathlib import Path
from typing import Optional

COLUMNS = ("seed", "step", "wall_s", "updates", "eval_success", "eval_collision", "eval_success_family_validation_static",
           "eval_success_family_validation_dynamic", "train_success_100", "preact_abs", "critic_loss")


def read_runs(runs: Path) -> dict[int, list[dict]]:
    """Seed -> its evaluation rows (numbers as floats, missing as None)."""
    out = {}
    for d in sorted(runs.glob("seed*")):
        m = re.fullmatch(r"seed(\d+)", d.name)
        if not m or not (d / "log.csv").is_file():
            continue
        with open(d / "log.csv", newline="") as f:
            rows = [{k: (float(v) if v not in ("", None) else None) for k, v in r.items()} for r in csv.DictReader(f)]
        out[int(m.group(1))] = rows
    return out


def collapsed(rows: list[dict]) -> bool:
    """No evaluation success at the last two evaluations after the warm-up (with updates)."""
    tail = [r for r in rows if (r.get("updates") or 0) > 0][-2:]
    return len(tail) == 2 and all((r.get("eval_success") or 0.0) == 0.0 for r in tail)


def write(runs: dict[int, list[dict]], prefix: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prefix.parent.mkdir(parents=True, exist_ok=True)
    with open(prefix.with_suffix(".csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for seed, rows in runs.items():
            for r in rows:
                w.writerow([seed] + [r.get(c) for c in COLUMNS[1:]])
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for seed, rows in runs.items():
        ax.plot([r["step"] for r in rows], [r["eval_success"] for r in rows], "o-", ms=3,
                label=f"seed {seed}" + (" (collapsed)" if collapsed(rows) else ""))
    ax.set_xlabel("environment steps")
    ax.set_ylabel("validation success")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(prefix.with_suffix(".png"), dpi=110)
    plt.close(fig)


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gr_drl_ros.training.curves", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", type=Path, help="folder with seed*/log.csv")
    p.add_argument("--out", type=Path, default=None, help="write PREFIX.csv and PREFIX.png")
    p.add_argument("--title", default="TD3 validation success per seed (training world family)")
    a = p.parse_args(argv)
    runs = read_runs(a.runs)
    if not runs:
        print(f"curves: error: no seed*/log.csv under {a.runs}", file=sys.stderr)
        return 2
    steps = sorted({int(r["step"]) for rows in runs.values() for r in rows})
    print("seed | " + " | ".join(f"{s // 1000}k" for s in steps) + " | wall s | collapsed")
    for seed, rows in runs.items():
        by = {int(r["step"]): r for r in rows}
        cells = [f"{by[s]['eval_success']:.2f}" if s in by else "-" for s in steps]
        print(f"{seed} | " + " | ".join(cells) + f" | {rows[-1]['wall_s']:.0f} | {'yes' if collapsed(rows) else 'no'}")
    n = sum(collapsed(rows) for rows in runs.values())
    print(f"collapsed: {n} of {len(runs)} seeds")
    if a.out:
        write(runs, a.out, a.title)
        print(f"wrote {a.out.with_suffix('.csv')} and {a.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
