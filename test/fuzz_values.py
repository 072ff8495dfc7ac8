"""Hypothesis strategies shared by the fuzz suites (test_fuzz_*.py): hostile values of every
kind a YAML file, a flag or a checkpoint can carry."""

from __future__ import annotations

import copy
from typing import Any

from hypothesis import strategies as st

#: numbers that break naive checks: non-finite, huge, tiny, negative zero, big integers
NASTY_FLOATS = st.sampled_from([float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 1e-320, -0.0,
                                0.0, 1e12, -1e12])
NUMBERS = st.one_of(NASTY_FLOATS, st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-(10**30), max_value=10**30), st.integers(-3, 3),
                    st.floats(-10, 10))
SCALARS = st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=8))
#: any YAML-able value, a few levels deep
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=4)),
                      max_leaves=8)


def paths_of(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path into nested dicts/lists (the places a mutation can land)."""
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths_of(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += paths_of(v, prefix + (i,))
    return out


def mutated(base: dict, draw, n_max: int = 3) -> dict:
    """A deep copy of ``base`` with up to ``n_max`` places replaced by hostile values (or deleted)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, n_max))):
        places = paths_of(doc)
        if not places:
            break
        path = draw(st.sampled_from(places))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        if draw(st.integers(0, 9)) == 0 and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(VALUES)
    return doc
