"""Stamp conversions (gr_drl_ros.nodes.conversions): integer nanoseconds round-trip exactly over
the whole int32 seconds range of builtin_interfaces/Time, nanoseconds carry into seconds and
never clamp, float seconds land on the nearest nanosecond, bad input is refused by name."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Time
from hypothesis import given
from hypothesis import strategies as st

from gr_drl_ros.nodes.conversions import (NS_PER_S, STAMP_SEC_MAX, STAMP_SEC_MIN, ns_to_stamp, sec_to_stamp,
                                          stamp_to_ns, stamp_to_sec)

#: every nanosecond count whose seconds fit the int32 ``sec`` field
NS = st.integers(min_value=STAMP_SEC_MIN * NS_PER_S, max_value=STAMP_SEC_MAX * NS_PER_S + NS_PER_S - 1)


@given(NS)
def test_ns_round_trips_exactly_through_a_stamp(ns):
    t = Time()
    ns_to_stamp(ns, t)
    assert 0 <= t.nanosec < NS_PER_S
    assert stamp_to_ns(t) == ns


@given(st.integers(min_value=STAMP_SEC_MIN, max_value=STAMP_SEC_MAX), st.integers(min_value=0, max_value=NS_PER_S - 1))
def test_stamp_round_trips_exactly_through_ns(sec, nanosec):
    t, back = Time(sec=sec, nanosec=nanosec), Time()
    ns_to_stamp(stamp_to_ns(t), back)
    assert (back.sec, back.nanosec) == (sec, nanosec)


@pytest.mark.parametrize("ns", [STAMP_SEC_MIN * NS_PER_S - 1, (STAMP_SEC_MAX + 1) * NS_PER_S])
def test_ns_outside_the_int32_seconds_range_is_refused(ns):
    with pytest.raises(ValueError, match="outside the int32 seconds range"):
        ns_to_stamp(ns, Time())


@pytest.mark.parametrize("bad", [1.5, "3", True, None])
def test_ns_must_be_an_integer(bad):
    with pytest.raises(ValueError, match="must be an integer"):
        ns_to_stamp(bad, Time())


def test_float_seconds_carry_instead_of_clamping():
    # ten steps of 0.1 s added as floats: 0.9999999999999999, which is 1 s to the nanosecond
    t = 0.0
    for _ in range(10):
        t += 0.1
    assert t < 1.0
    stamp = Time()
    sec_to_stamp(t, stamp)
    assert (stamp.sec, stamp.nanosec) == (1, 0)
    sec_to_stamp(41.9999999996, stamp)
    assert (stamp.sec, stamp.nanosec) == (42, 0)
    sec_to_stamp(-0.25, stamp)
    assert (stamp.sec, stamp.nanosec) == (-1, 750_000_000)
    with pytest.raises(ValueError, match="must be finite"):
        sec_to_stamp(math.nan, stamp)


@given(st.integers(min_value=0, max_value=10**7), st.sampled_from([10_000_000, 33_333_333, 100_000_000]))
def test_float_seconds_of_a_step_count_give_the_exact_stamp(steps, dt_ns):
    # what a float-seconds caller of a sim clock at steps * dt gets back: the exact stamp
    ns = steps * dt_ns
    stamp = Time()
    sec_to_stamp(ns / NS_PER_S, stamp)
    assert stamp_to_ns(stamp) == ns
    assert stamp_to_sec(stamp) == pytest.approx(ns / NS_PER_S, abs=1e-9)
