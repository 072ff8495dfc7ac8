"""Parameter specs: one table per executable from which declarations, checks and flags come.

A node lists its parameters once, as :class:`ParamSpec` rows (name, default, type,
description, range or choices, read-only, the README's columns). From that table:

- :func:`declare` declares every parameter with a ``ParameterDescriptor`` (description,
  ``read_only``, integer/floating-point range, the allowed values as ``additional_constraints``)
  and returns the checked values; a bad value from ``--ros-args -p NAME:=VALUE`` or a params
  file raises :class:`ParameterError`, one line naming the parameter, the value and what is
  allowed, whatever rclpy itself would have said (wrong type, out of range);
- :func:`check` applies the same rule to a value from anywhere else (a command-line flag, a
  config dataclass), so a flag and its parameter are refused with the same words;
  :class:`Flags` makes argparse options from rows (default, help, that refusal);
- :func:`on_set_callback` refuses live changes that break the rule (including the requests
  that would undeclare a parameter or change its type), for nodes with live parameters;
- :func:`exit_code_for` prints a start-up error as the one line ``PROG: MESSAGE`` and gives
  exit code 2, the convention of every executable of the package;
- :mod:`gr_drl_ros.nodes.param_docs` writes the README's tables and the params files'
  comments from the tables.

The nodes' tables are ``nodes/sim_params.py``, ``nodes/navigator_params.py``,
``nodes/recognizer_params.py`` and ``bags/record.py``'s ``PARAMS``; ``bags/replay.py``'s
``FLAGS`` are flags only.

Example::

    SPECS = (ParamSpec("rate", 1.0, "playback speed factor", lo=0.001, hi=1000.0),)
    values = declare(node, SPECS)         # raises ParameterError on a bad -p rate:=...

rclpy is imported only inside the functions that talk to a node, so the table and
:func:`check` serve pure code and tests too.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Optional, Sequence

#: the parameter types a spec can have; ``list`` is an array (of strings, or floats)
_TYPES = (bool, int, float, str, list)
#: "the spec's default" for :meth:`Flags.add` (None means "not given" there)
_FROM_SPEC = object()


class ParameterError(ValueError):
    """A parameter or flag value is refused; the message is one line naming it, the value and the rule."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: what it is called, holds and accepts, and how the docs show it.

    Attributes:
        name: the ROS parameter name (``max_bag_size``).
        default: the value when nothing overrides it.
        description: one line for ``ros2 param describe`` (and the params files' comments).
        type: ``bool``, ``int``, ``float``, ``str`` or ``list``; inferred from ``default``
            when omitted. An integer is accepted for a ``float`` parameter.
        lo, hi: inclusive range of a number (``None``: unbounded on that side; floats must
            be finite in any case, or NaN where ``nan``).
        read_only: changing it on a running node makes no sense (it shaped what was built).
        nonempty: a string or list must not be empty.
        item: the element type of a ``list``: ``str`` (a string array) or ``float`` (a double
            array; integers are accepted and become floats).
        choices: the values a string (or each element of a string list) may take.
        nan: a float may also be NaN (a parameter's "not given").
        lo_open: ``lo`` itself is excluded (``(0, 1]``); ROS ranges are inclusive, so the
            descriptor says ``[lo, hi]`` and the node refuses ``lo`` itself.
        dynamic: declared with dynamic typing (an empty double array has no ROS type of its
            own: rclpy types ``[]`` as a byte array).
        rclpy: declared by rclpy itself (``use_sim_time``): listed in the docs, never declared.
        doc: the README's "meaning" column (markdown; default: ``description``).
        doc_default, doc_range: the README's "default" and "range" columns where the value
            alone says it badly (a machine path, a rule no range can state); default: made from
            ``default`` and the rule.
        range_note: words appended to the made range column (``0 = no split``).
        live: the README's "live" column (default: ``no`` if read-only, else ``yes``).
    """

    name: str
    default: Any
    description: str
    type: Optional[type] = None
    lo: Optional[float] = None
    hi: Optional[float] = None
    read_only: bool = False
    nonempty: bool = False
    item: type = str
    choices: tuple = ()
    nan: bool = False
    lo_open: bool = False
    dynamic: bool = False
    rclpy: bool = False
    doc: str = ""
    doc_default: str = ""
    doc_range: str = ""
    range_note: str = ""
    live: str = ""

    @property
    def kind(self) -> type:
        if self.type is not None:
            return self.type
        for t in _TYPES:  # bool before int: True is an int too
            if isinstance(self.default, t) or (t is list and isinstance(self.default, tuple)):
                return t
        raise TypeError(f"parameter {self.name}: cannot infer a type from default {self.default!r}")

    def bounds(self) -> str:
        """The numeric range in words (``[0.01, 60]``, ``(0, 1]``, ``>= 0``), or ''."""
        lo, hi = (None if b is None else format_number(b, self.kind is int) for b in (self.lo, self.hi))
        if lo is not None and hi is not None:
            return f"{'(' if self.lo_open else '['}{lo}, {hi}]"
        if lo is not None:
            return f"{'>' if self.lo_open else '>='} {lo}"
        if hi is not None:
            return f"<= {hi}"
        return ""

    def allowed(self) -> str:
        """What the parameter accepts, in words (``a number in [0.01, 60]``)."""
        k = self.kind
        if k is bool:
            return "true or false"
        if self.choices:
            names = ", ".join(self.choices)
            return f"a list of: {names}" if k is list else f"one of {names}"
        if k is str:
            return "a non-empty string" if self.nonempty else "a string"
        if k is list:
            what = "finite numbers" if self.item is float else "strings"
            return f"a non-empty list of {what}" if self.nonempty else f"a list of {what}"
        what = "an integer" if k is int else "a finite number"
        rule = self.bounds()
        text = f"{what} in {rule}" if rule.startswith(("[", "(")) else f"{what} {rule}".rstrip()
        return text + " or NaN" if self.nan else text


def format_number(x: float, integer: bool = False) -> str:
    """A bound as people write it: ``3600``, ``0.001``, ``1e-6``, ``1e6``, ``2^31-1``."""
    if integer or float(x).is_integer():
        n = int(x)
        if n >= 65535 and (n + 1) & n == 0:  # 2^k - 1, the usual seed bound
            return f"2^{(n + 1).bit_length() - 1}-1"
        if abs(n) < 100_000:
            return str(n)
    return re.sub(r"e([-+])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), f"{x:g}")


def rclpy_specs(sim_time_doc: str = "follow `/clock`", sim_time_range: str = "") -> tuple:
    """The rows of the two parameters every rclpy node declares itself (for the docs only)."""
    return (ParamSpec("use_sim_time", False, "follow /clock", rclpy=True, doc=sim_time_doc, doc_range=sim_time_range),
            ParamSpec("start_type_description_service", True, "rclpy's type description service", rclpy=True,
                      read_only=True))


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _number(value: Any, nan: bool = False) -> Optional[float]:
    """``value`` as a float if it is a finite number (or NaN where allowed), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        out = float(value)
    except OverflowError:  # an integer beyond float range
        return None
    return out if math.isfinite(out) or (nan and math.isnan(out)) else None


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
        out = _number(value, spec.nan)
        ok = out is not None
    elif k is str:
        ok = isinstance(value, str) and (bool(value) or not spec.nonempty)
    elif k is list and isinstance(value, (list, tuple)):
        items = [_number(v) for v in value] if spec.item is float else list(value)
        ok = (all(isinstance(v, float) if spec.item is float else isinstance(v, str) for v in items)
              and (bool(value) or not spec.nonempty))
        out = tuple(items) if ok else value
    if ok and spec.choices:
        ok = all(v in spec.choices for v in (out if k is list else (out,)))
    if ok and k in (int, float) and not math.isnan(out):
        ok = ((spec.lo is None or out > spec.lo or (out == spec.lo and not spec.lo_open))
              and (spec.hi is None or out <= spec.hi))
    if not ok:
        raise ParameterError(f"{label or 'parameter ' + spec.name}: got {_short(value)}; "
                             f"allowed: {spec.allowed()}")
    return out


def descriptor(spec: ParamSpec):
    """The ``ParameterDescriptor`` of a spec (description, read-only, range, constraints)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                            additional_constraints=spec.allowed(), dynamic_typing=spec.dynamic)
    k = spec.kind
    if k is list and not spec.dynamic:
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY if spec.item is float else ParameterType.PARAMETER_STRING_ARRAY
    if k is int and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
    if k is float and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi),
                                                     step=0.0)]
    return d


def _declared_value(spec: ParamSpec, default: Any) -> Any:
    """The default in the form rclpy declares (arrays as lists, floats as floats)."""
    if spec.kind is list:
        return [float(v) for v in default] if spec.item is float else list(default)
    if spec.kind is float:
        return float(default)
    return default


def declare(node, specs: Sequence[ParamSpec], defaults: Optional[dict] = None, strict: bool = False) -> dict:
    """Declare ``specs`` on ``node`` (the ``rclpy`` rows excepted) and return ``{name: value}``.

    Args:
        node: an ``rclpy.node.Node``.
        specs: the table.
        defaults: values that replace a spec's default (e.g. from command-line flags; check
            them first with :func:`check` so a bad flag is named as the flag).
        strict: rclpy judges a given value's type and range (a ``ParameterException`` in its
            own words propagates, an integer for a float included) and the values come back
            as declared, for the node to judge by its own rules; otherwise every value is
            judged by :func:`check` (which takes an integer for a float) and comes back checked.

    Raises:
        ParameterError: a value given with ``-p`` or a params file is refused (one line).
        rclpy.exceptions.ParameterException: the same, with ``strict``.
    """
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import ParameterException

    out = {}
    for spec in specs:
        if spec.rclpy:
            continue
        default = (defaults or {}).get(spec.name, spec.default)
        if strict:
            out[spec.name] = node.declare_parameter(spec.name, _declared_value(spec, default), descriptor(spec)).value
            continue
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


class Flags:
    """Command-line options made from spec rows: type, default and help from the table, and the
    refusal in :func:`check`'s words (``--sigma: got -1.0; allowed: a finite number in [0.001, 10]``),
    so a flag and the node parameter it stands for accept the same values.

    Example::

        flags = Flags(parser)
        flags.add(SPEC["sigma"])                      # --sigma, default and help from the row
        flags.add(SPEC["filter_mode"], "--mode")      # another flag name
        args = parser.parse_args(argv)
        flags.check(args)                             # raises ParameterError naming the flag
    """

    _PARSE = {int: int, float: float, str: str}

    def __init__(self, parser) -> None:
        self.parser = parser
        self._added: list[tuple[str, ParamSpec, str]] = []

    def add(self, spec: ParamSpec, flag: Optional[str] = None, *, default: Any = _FROM_SPEC,
            help: Optional[str] = None, metavar: Optional[str] = None) -> None:
        """Add ``flag`` (default ``--NAME`` with dashes) for ``spec``.

        Args:
            spec: the row; an ``int``, ``float`` or ``str`` parameter.
            flag: the option's name.
            default: the flag's default (``None``: "not given", e.g. to keep another default);
                default: the spec's.
            help: what the flag does (default: the spec's description); the allowed values and
                the default are appended.
            metavar: as argparse's (default: the choices, ``{a,b}``).
        """
        if spec.kind not in self._PARSE:
            raise TypeError(f"parameter {spec.name}: a {spec.kind.__name__} parameter has no flag form")
        flag = flag or "--" + spec.name.replace("_", "-")
        value = spec.default if default is _FROM_SPEC else default
        text = f"{help or spec.description}; {spec.allowed()}"
        if value is not None:
            text += " (default: %(default)s)"
        action = self.parser.add_argument(flag, type=self._PARSE[spec.kind], default=value, help=text,
                                          metavar=metavar or ("{" + ",".join(spec.choices) + "}" if spec.choices
                                                              else None))
        self._added.append((action.dest, spec, flag))

    def check(self, args) -> None:
        """Check every added flag's value in ``args`` (a ``None`` is "not given"), in place.

        Raises:
            ParameterError: one line naming the flag, the value and what is allowed.
        """
        for dest, spec, flag in self._added:
            value = getattr(args, dest)
            if value is not None:
                setattr(args, dest, check(spec, value, flag))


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
