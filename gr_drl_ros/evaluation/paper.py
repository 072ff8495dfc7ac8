"""The paper's numbers (Fang et al. 2023, Tables 1-4) that the reports print beside ours, and
how a sweep's worlds map onto the paper's columns. No rclpy."""

from __future__ import annotations

from typing import NamedTuple


class PaperCell(NamedTuple):
    """One condition of the paper's Tables 1-2, each metric as (dynamic, static). The paper's
    "prec" column is its top-1 accuracy (design section 5); "acc" is one-vs-rest."""

    acc: tuple
    prec: tuple
    rec: tuple
    f1: tuple


#: paper column index of each world label
DYNAMIC, STATIC = 0, 1

#: Tables 1-2, by condition name
PAPER_T12 = {
    "sampling-5": PaperCell((.90, .94), (.74, .86), (.74, .86), (.74, .86)),
    "sampling-10": PaperCell((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
    "sampling-30": PaperCell((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
    "sampling-50": PaperCell((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
    "sampling-100": PaperCell((.94, .96), (.84, .89), (.84, .89), (.84, .89)),
    "failure-5": PaperCell((.82, .83), (.56, .58), (.58, .60), (.57, .59)),
    "failure-10": PaperCell((.86, .89), (.66, .72), (.66, .72), (.66, .72)),
    "failure-30": PaperCell((.87, .90), (.68, .76), (.68, .76), (.68, .76)),
    "failure-50": PaperCell((.87, .90), (.68, .76), (.68, .76), (.68, .76)),
    "failure-100": PaperCell((.92, .96), (.79, .89), (.79, .89), (.79, .89)),
}
#: Table 2 as printed: (acc dynamic, acc static, prec dynamic, prec static); its rec and F1 equal prec
_TABLE2 = {
    "gaussian-10db-100": (.92, .96, .81, .90), "gaussian-50db-100": (.93, .97, .82, .93),
    "gaussian-80db-100": (.93, .97, .82, .93), "gaussian-10db-50": (.88, .92, .69, .80),
    "gaussian-50db-50": (.92, .97, .81, .92), "gaussian-80db-50": (.92, .97, .81, .93),
    "laplace-10db-100": (.83, .92, .57, .80), "laplace-50db-100": (.84, .94, .60, .84),
    "laplace-80db-100": (.86, .96, .64, .90), "laplace-10db-50": (.78, .88, .46, .71),
    "laplace-50db-50": (.82, .91, .54, .77), "laplace-80db-50": (.84, .94, .59, .84),
    "poisson-10db-100": (.86, .95, .64, .87), "poisson-50db-100": (.93, .96, .82, .90),
    "poisson-80db-100": (.94, .97, .84, .93), "poisson-10db-50": (.61, .60, .02, .00),
    "poisson-50db-50": (.92, .60, .81, .00), "poisson-80db-50": (.93, .95, .82, .87),
}
for _name, (_acc_d, _acc_s, _prec_d, _prec_s) in _TABLE2.items():
    PAPER_T12[_name] = PaperCell((_acc_d, _acc_s), (_prec_d, _prec_s), (_prec_d, _prec_s), (_prec_d, _prec_s))

#: Tables 3-4: recognition time in seconds (dynamic, static)
PAPER_TIME = {
    "sampling-5": (10.68, 10.17), "sampling-10": (10.55, 9.90), "sampling-30": (10.54, 9.73),
    "sampling-50": (10.53, 9.67), "sampling-100": (10.51, 9.66),
    "gaussian-10db-100": (11.00, 10.30), "gaussian-50db-100": (10.86, 10.12), "gaussian-80db-100": (10.63, 10.00),
    "gaussian-10db-50": (11.18, 10.83), "gaussian-50db-50": (11.17, 10.72), "gaussian-80db-50": (11.07, 10.72),
}

#: how the reports name each recogniser
LABELS = {"maxutil": "GR_DRL maxutil (paper)",
          "advantage": "GR_DRL advantage", "likelihood": "GR_DRL likelihood", "boltzmann": "GR_DRL boltzmann",
          "cost": "cost-based, 8-conn. Dijkstra (Masters & Sardina)", "cost_fmm": "cost-based, fast marching",
          "nearest": "reference floor: nearest goal", "heading": "reference floor: goal headed at"}
#: what each reference recogniser (:mod:`gr_drl_ros.core.reference`) says, for the reports' text
REFERENCE_NOTES = {"nearest": "the goal nearest the current position", "heading": "the goal the robot is heading at"}


def references_note(recognizers) -> str:
    """A sentence naming the reference floors among ``recognizers`` ("" when there are none)."""
    refs = [r for r in recognizers if r in REFERENCE_NOTES]
    if not refs:
        return ""
    what = "; ".join(f"`{r}`: {REFERENCE_NOTES[r]}" for r in refs)
    return (f"{' and '.join(f'`{r}`' for r in refs)} {'are' if len(refs) > 1 else 'is a'} reference "
            f"floor{'s' if len(refs) > 1 else ''}, with no model of the robot ({what}); a recogniser that "
            "does not beat them has learned nothing a ruler and a compass would not tell.")


def label(recognizer: str) -> str:
    """The reports' name of a recogniser (its key when it has none); ``default`` is named by
    the node's default settings."""
    if recognizer == "default":
        from gr_drl_ros.core.recognizer import RecognizerConfig

        c = RecognizerConfig()
        parts = [c.measure] + [f"forgetting {c.forgetting:g}"] * (c.forgetting > 0) + ["hold"] * (c.hold_below > 0) \
            + ["advantage term"] * (c.advantage_weight > 0) + ["distance term"] * (c.distance_weight > 0) \
            + ["own-actor check"] * (c.own_actor_prior > 0)
        return f"GR_DRL default ({', '.join(parts)})"
    return LABELS.get(recognizer, recognizer)


def paper_top1(condition: str, column: int):
    """The paper's top-1 accuracy (its "prec") of a condition in a column, or None."""
    cell = PAPER_T12.get(condition)
    return None if cell is None else cell.prec[column]


def world_columns(doc: dict) -> list[tuple[str, int]]:
    """(world key, paper column: :data:`DYNAMIC` or :data:`STATIC`) of a sweep document, dynamic first."""
    worlds = doc["worlds"]
    order = sorted(worlds, key=lambda k: DYNAMIC if worlds[k]["label"] == "dynamic" else STATIC)
    return [(k, DYNAMIC if worlds[k]["label"] == "dynamic" else STATIC) for k in order]
