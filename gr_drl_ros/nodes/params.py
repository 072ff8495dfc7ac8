"""Parameter specs: one table per executable from which declarations, checks and flags come.

A node lists its parameters once, as :class:`ParamSpec` rows (name, default, type,
description, inclusive range, read-only). From that table:

- :func:`declare` declares every parameter with a ``ParameterDescriptor`` (description,
  ``read_only``, integer/floating-point range, the allowed values as ``additional_constraints``)
  and returns the checked values; a bad value from ``--ros-args -p NAME:=VALUE`` or a params
  file raises :class:`ParameterError`, one line naming the parameter, the value and what is
  allowed, whatever rclpy itself would have said (wrong type, out of range);
- :func:`check` applies the same rule to a value from anywhere else (a command-line flag, a
  config dataclass), so a flag and its parameter are refused with the same words;
- :func:`on_set_callback` refuses live changes that break the rule (including the requests
  that would undeclare a parameter or change its type), for nodes with live parameters;
- :func:`exit_code_for` prints a start-up error as the one line ``PROG: MESSAGE`` and gives
  exit code 2, the convention of every executable of the package.

Example::

    SPECS = (ParamSpec("rate", 1.0, "playback speed factor", lo=0.001, hi=1000.0),)
    values = declare(node, SPECS)         # raises ParameterError on a bad -p rate:=...

rclpy is imported only inside the functions that talk to a node, so the table and
:func:`check` serve pure code and tests too.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Optional, Sequence

#: the parameter types a spec can have; ``list`` is a string array
_TYPES = (bool, int, float, str, list)


class ParameterError(ValueError):
    """A parameter or flag value is refused; the message is one line naming it, the value and the rule."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: what it is called, holds and accepts.

    Attributes:
        name: the ROS parameter name (``max_bag_size``).
        default: the value when nothing overrides it.
        description: one line for ``ros2 param describe``.
        type: ``bool``, ``int``, ``float``, ``str`` or ``list`` (of strings); inferred from
            ``default`` when omitted. An integer is accepted for a ``float`` parameter.
        lo, hi: inclusive range of a number (``None``: unbounded on that side; floats must
            be finite in any case).
        read_only: changing it on a running node makes no sense (it shaped what was built).
        nonempty: a string or list must not be empty.
    """

    name: str
    default: Any
    description: str
    type: Optional[type] = None
    lo: Optional[float] = None
    hi: Optional[float] = None
    read_only: bool = False
    nonempty: bool = False

    @property
    def kind(self) -> type:
        if self.type is not None:
            return self.type
        for t in _TYPES:  # bool before int: True is an int too
            if isinstance(self.default, t) or (t is list and isinstance(self.default, tuple)):
                return t
        raise TypeError(f"parameter {self.name}: cannot infer a type from default {self.default!r}")

    def allowed(self) -> str:
        """What the parameter accepts, in words (``a number in [0.01, 60]``)."""
        k = self.kind
        if k is bool:
            return "true or false"
        if k is str:
            return "a non-empty string" if self.nonempty else "a string"
        if k is list:
            return "a non-empty list of strings" if self.nonempty else "a list of strings"
        what = "an integer" if k is int else "a finite number"
        lo, hi = (None if b is None else (str(int(b)) if k is int else f"{b:g}") for b in (self.lo, self.hi))
        if lo is not None and hi is not None:
            return f"{what} in [{lo}, {hi}]"
        if lo is not None:
            return f"{what} >= {lo}"
        if hi is not None:
            return f"{what} <= {hi}"
        return what


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def check(spec: ParamSpec, value: Any, label: Optional[str] = None) -> Any:
    """``value`` if ``spec`` accepts it (an int for a float becomes a float, a list a tuple).

    Args:
        spec: the rule.
        value: the candidate value.
        label: how the user gave it (``--flush-interval``); default ``parameter NAME``.

    Raises:
        ParameterError: one line, ``LABEL: got VALUE; allowed: ...``.
    """
    k = spec.kind
    ok, out = False, value
    if k is bool:
        ok = isinstance(value, bool)
    elif k is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif k is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok:
            try:
                out = float(value)
            except OverflowError:  # an integer beyond float range
                ok = False
            ok = ok and math.isfinite(out)
    elif k is str:
        ok = isinstance(value, str) and (bool(value) or not spec.nonempty)
    elif k is list:
        ok = (isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
              and (bool(value) or not spec.nonempty))
        out = tuple(value) if ok else value
    if ok and k in (int, float):
        ok = (spec.lo is None or out >= spec.lo) and (spec.hi is None or out <= spec.hi)
    if not ok:
        raise ParameterError(f"{label or 'parameter ' + spec.name}: got {_short(value)}; "
                             f"allowed: {spec.allowed()}")
    return out


def descriptor(spec: ParamSpec):
    """The ``ParameterDescriptor`` of a spec (description, read-only, range, constraints)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                            additional_constraints=spec.allowed())
    k = spec.kind
    if k is list:
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    if k is int and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
    if k is float and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi),
                                                     step=0.0)]
    return d


def _declared_value(spec: ParamSpec, default: Any) -> Any:
    """The default in the form rclpy declares (string arrays as lists, floats as floats)."""
    if spec.kind is list:
        return list(default)
    if spec.kind is float:
        return float(default)
    return default


def declare(node, specs: Sequence[ParamSpec], defaults: Optional[dict] = None) -> dict:
    """Declare ``specs`` on ``node`` and return ``{name: checked value}``.

    Args:
        node: an ``rclpy.node.Node``.
        specs: the table.
        defaults: values that replace a spec's default (e.g. from command-line flags; check
            them first with :func:`check` so a bad flag is named as the flag).

    Raises:
        ParameterError: a value given with ``-p`` or a params file is refused (one line).
    """
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import ParameterException

    out = {}
    for spec in specs:
        default = (defaults or {}).get(spec.name, spec.default)
        try:
            value = node.declare_parameter(spec.name, _declared_value(spec, default), descriptor(spec)).value
        except ParameterException:
            # rclpy refused the override (type or range) in its own words: declare the name
            # untyped to read the given value back and judge it by the spec (which takes an
            # integer for a float; a live change is then checked by on_set_callback)
            value = node.declare_parameter(spec.name, None, ParameterDescriptor(
                dynamic_typing=True, description=spec.description, read_only=spec.read_only,
                additional_constraints=spec.allowed())).value
        out[spec.name] = check(spec, value)
    return out


def on_set_callback(specs: Iterable[ParamSpec]) -> Callable:
    """A callback for ``node.add_on_set_parameters_callback`` that applies the specs to live sets."""
    from rcl_interfaces.msg import SetParametersResult

    table = {s.name: s for s in specs}

    def callback(params) -> SetParametersResult:
        for p in params:
            spec = table.get(p.name)
            if spec is None:
                continue
            try:
                check(spec, p.value)
            except ParameterError as e:
                return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    return callback


def exit_code_for(prog: str, error: BaseException) -> int:
    """Print ``PROG: ERROR`` (one line) on stderr and return 2, the start-up refusal code."""
    text = " ".join(str(error).split()) or type(error).__name__
    print(f"{prog}: {text}", file=sys.stderr, flush=True)
    return 2
