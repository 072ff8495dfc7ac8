"""The parameter tables as documentation: the README's tables and the params files' comments.

    python -m gr_drl_ros.nodes.param_docs --write    # regenerate them from the tables
    python -m gr_drl_ros.nodes.param_docs --check    # exit 1 naming what is stale

The README holds one table per node between ``<!-- params:NODE -->`` and ``<!-- /params -->``;
in ``config/NODE.yaml`` the comment after each parameter (also after a commented-out one) says
what it is, what it accepts and whether it changes live. Both are written from the
:class:`~gr_drl_ros.nodes.params.ParamSpec` tables the nodes declare from, so they cannot say
something else than the code (``test/test_param_docs.py`` runs the check). The check also
refuses a params file that sets a parameter the node does not have, or a value the table
does not accept. Works on a source checkout (the README and ``config/`` are not installed).
"""

from __future__ import annotations

import argparse
import importlib
import math
import re
import sys
from pathlib import Path
from typing import Optional, Sequence

from gr_drl_ros.nodes.params import ParameterError, ParamSpec, check

#: (node, module holding its table, the table's name there, its params file under config/)
TABLES = (
    ("sim_node", "gr_drl_ros.nodes.sim_params", "SPECS", "sim_node.yaml"),
    ("navigator_node", "gr_drl_ros.nodes.navigator_params", "SPECS", "navigator.yaml"),
    ("recognizer_node", "gr_drl_ros.nodes.recognizer_params", "SPECS", "recognizer.yaml"),
    ("record_bag", "gr_drl_ros.bags.record", "PARAMS", "record.yaml"),
)
HEADER = "| parameter | type | default | range | live | meaning |\n|---|---|---|---|---|---|"
END_MARK = "<!-- /params -->"
#: the params files' comments start at this column at least (aligned within a file)
COMMENT_COLUMN = 29
#: ``KEY: VALUE  # comment`` in a params file, also commented out (``# KEY: VALUE``)
_LINE = re.compile(r"^(?P<lead>\s+(?:#\s*)?)(?P<key>[a-z_][a-z0-9_]*):(?P<value>[^#]*?)\s*(?:#.*)?$")


def table(node: str) -> tuple:
    """The spec table of ``node`` (one of :data:`TABLES`)."""
    for name, module, attr, _ in TABLES:
        if name == node:
            return getattr(importlib.import_module(module), attr)
    raise KeyError(f"no parameter table for node '{node}' (have {', '.join(t[0] for t in TABLES)})")


def _plain(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_plain(v) for v in value) + "]"
    return str(value) if value != "" else "''"


def type_text(spec: ParamSpec) -> str:
    k = spec.kind
    if k is list:
        return "double[]" if spec.item is float else "string[]"
    return {bool: "bool", int: "int", float: "double", str: "string"}[k]


def default_text(spec: ParamSpec) -> str:
    if spec.doc_default:
        return spec.doc_default
    if isinstance(spec.default, float) and math.isnan(spec.default):
        return "NaN"
    return f"`{_plain(spec.default)}`"


def range_text(spec: ParamSpec) -> str:
    """The README's range column: the spec's own words, else its choices or bounds (``lo .. hi``)."""
    if spec.doc_range:
        return spec.doc_range
    if spec.choices:
        names = ", ".join(f"`{c}`" for c in spec.choices)
        text = f"any of {names}" if spec.kind is list else names
    elif spec.kind in (int, float):
        text = spec.bounds()
        if text.startswith("["):  # inclusive on both sides: the README's "lo .. hi"
            text = text[1:-1].replace(", ", " .. ")
        if spec.nan:
            text = f"{text}, or NaN" if text else "finite or NaN"
    else:
        text = "non-empty" if spec.nonempty else ""
    return "; ".join(t for t in (text, spec.range_note) if t)


def live_text(spec: ParamSpec) -> str:
    return spec.live or ("no" if spec.read_only else "yes")


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    rows = [(f"`{s.name}`", type_text(s), default_text(s), range_text(s), live_text(s), s.doc or s.description)
            for s in specs]
    return "\n".join([HEADER, *("|" + "|".join(f" {c} " if c else " " for c in row) + "|" for row in rows)])


def yaml_comment(spec: ParamSpec) -> str:
    """One line for a params file: what the parameter is, what it accepts, when it applies."""
    when = "read-only" if spec.read_only else ("" if re.search(r"\blive\b", spec.description) else "live")
    rule = range_text(spec)
    if spec.choices and all(c in spec.description for c in spec.choices):
        rule = ""  # the description names them already
    return f"{spec.description} ({'; '.join(t for t in (rule, when) if t)})".replace("`", "")


def render_readme(text: str) -> tuple[str, list[str]]:
    """``text`` with every node's table regenerated; and the problems (a missing marker)."""
    problems = []
    for node, *_ in TABLES:
        start = f"<!-- params:{node} -->"
        i = text.find(start)
        j = text.find(END_MARK, i + len(start)) if i >= 0 else -1
        if i < 0 or j < 0:
            problems.append(f"README.md: no '{start}' ... '{END_MARK}' around the {node} table")
            continue
        text = text[:i + len(start)] + "\n" + markdown_table(table(node)) + "\n" + text[j:]
    return text, problems


def render_yaml(text: str, specs: Sequence[ParamSpec], fname: str) -> tuple[str, list[str]]:
    """A params file with the comment after each parameter regenerated; and the problems (a
    parameter the node does not have, a value the table refuses)."""
    import yaml

    by_name = {s.name: s for s in specs}
    problems = []
    try:
        doc = yaml.safe_load(text) or {}
        given = doc["/**"]["ros__parameters"]
    except (yaml.YAMLError, KeyError, TypeError) as e:
        return text, [f"config/{fname}: not a '/**: ros__parameters:' params file ({e})"]
    for key, value in given.items():
        if key not in by_name:
            problems.append(f"config/{fname}: '{key}' is not a parameter of this node")
            continue
        try:
            check(by_name[key], value, f"config/{fname}: {key}")
        except ParameterError as e:
            problems.append(str(e))
    lines = text.split("\n")
    matches = [(_LINE.match(line), n) for n, line in enumerate(lines)]
    code = {n: (f"{m['lead']}{m['key']}: {m['value'].strip()}", by_name[m["key"]])
            for m, n in matches if m and m["key"] in by_name}
    # aligned, but a long value (a list of topics) does not push every comment to its end
    width = max([COMMENT_COLUMN - 2, *(len(c) for c, _ in code.values() if len(c) < 2 * COMMENT_COLUMN)]) + 2
    for n, (c, spec) in code.items():
        lines[n] = f"{c.ljust(width)}# {yaml_comment(spec)}" if len(c) < width else f"{c}  # {yaml_comment(spec)}"
    return "\n".join(lines), problems


def _files(root: Path) -> list[tuple[Path, str, list[str]]]:
    """(path, regenerated text, problems) of the README and every params file."""
    readme = root / "README.md"
    if not readme.is_file():
        raise FileNotFoundError(f"{readme} not found: run this on a source checkout (or give --root)")
    out = [(readme, *render_readme(readme.read_text()))]
    for node, _, _, fname in TABLES:
        path = root / "config" / fname
        out.append((path, *render_yaml(path.read_text(), table(node), fname)))
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    from gr_drl_ros import paths

    ap = argparse.ArgumentParser(prog="python -m gr_drl_ros.nodes.param_docs", description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help="regenerate the README tables and params-file comments")
    mode.add_argument("--check", action="store_true", help="exit 1 naming every file that is stale")
    ap.add_argument("--root", type=Path, default=paths.SOURCE_ROOT, help="the checkout (default: %(default)s)")
    a = ap.parse_args(argv)
    try:
        files = _files(a.root)
    except (FileNotFoundError, OSError) as e:
        print(f"param_docs: {e}", file=sys.stderr)
        return 2
    problems = [p for _, _, ps in files for p in ps]
    stale = [path for path, new, _ in files if path.read_text() != new]
    if a.write:
        for path, new, _ in files:
            if path in stale:
                path.write_text(new)
                print(f"wrote {path.relative_to(a.root)}")
    elif stale:
        print("stale (run python -m gr_drl_ros.nodes.param_docs --write): "
              + ", ".join(str(p.relative_to(a.root)) for p in stale), file=sys.stderr)
    for p in problems:
        print(f"param_docs: {p}", file=sys.stderr)
    return 1 if problems or (stale and a.check) else 0


if __name__ == "__main__":
    sys.exit(main())
