"""Fuzzing the numeric command-line flags of replay_bag and record_bag and the parameter
checks behind them (gr_drl_ros.nodes.params). Property: a value is accepted only when it is in
the documented range, and otherwise refused with a ParameterError naming the flag and the
value; nothing else escapes. Only argument parsing runs: no DDS."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzz_values import NUMBERS, SCALARS
from gr_drl_ros.bags import record, replay
from gr_drl_ros.nodes.params import ParameterError, ParamSpec, check

#: a flag value as a user types it: any float's repr, a few spellings of the non-finite ones
FLAG_TEXT = st.one_of(NUMBERS.map(repr), st.sampled_from(["nan", "NaN", "inf", "-inf", "1e400", "-1e400", "0",
                                                          "-0", "1e-400", "  3 "]))


def _in_range(spec: ParamSpec, v: float) -> bool:
    return math.isfinite(v) and spec.lo <= v <= spec.hi


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(replay.FLAGS), FLAG_TEXT)
def test_replay_flag(spec, text):
    flag = "--" + spec.name.replace("_", "-")
    try:
        cfg = replay.parse_args(["some_bag", f"{flag}={text}"])  # "=": "-inf" is a value, not an option
    except ParameterError as e:
        assert str(e).startswith(f"{flag}: got ") and "allowed: a finite number in [" in str(e), e
        assert not _in_range(spec, float(text))
    else:
        assert _in_range(spec, getattr(cfg, spec.name)) and getattr(cfg, spec.name) == float(text)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["max_bag_size", "max_bag_duration", "flush_interval", "discovery_interval"]),
       FLAG_TEXT)
def test_record_flag(name, text):
    spec = record.SPECS[name]
    flag = "--" + name.replace("_", "-")
    try:
        cfg = record.parse_args(["-o", "b", "t", f"{flag}={text}"])
    except ParameterError as e:
        assert str(e).startswith(f"{flag}: got ") and spec.allowed() in str(e), e
    except SystemExit as e:  # argparse: not an integer for --max-bag-size (its own one line, exit 2)
        assert e.code == 2 and spec.kind is int
        with pytest.raises(ValueError):
            int(text)
    else:
        assert _in_range(spec, getattr(cfg, name))


SPECS = [ParamSpec("f", 1.0, "a float", lo=-2.5, hi=10.0), ParamSpec("i", 3, "an int", lo=0, hi=100),
         ParamSpec("b", False, "a bool"), ParamSpec("s", "x", "a string", nonempty=True),
         ParamSpec("l", ("a",), "a list", type=list), ParamSpec("u", 0.0, "unbounded float")]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(SPECS), st.one_of(SCALARS, st.lists(SCALARS, max_size=3)))
def test_check_accepts_exactly_the_documented_values(spec, value):
    try:
        out = check(spec, value)
    except ParameterError as e:
        msg = str(e)
        assert msg.startswith(f"parameter {spec.name}: got ") and spec.allowed() in msg and "\n" not in msg
        return
    k = spec.kind
    if k is float:
        assert isinstance(out, float) and math.isfinite(out) and not isinstance(value, bool)
        assert (spec.lo is None or out >= spec.lo) and (spec.hi is None or out <= spec.hi)
    elif k is int:
        assert type(value) is int and spec.lo <= out <= spec.hi
    elif k is bool:
        assert isinstance(out, bool)
    elif k is str:
        assert isinstance(out, str) and out
    else:
        assert isinstance(out, tuple) and all(isinstance(v, str) for v in out)
