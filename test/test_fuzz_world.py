"""Fuzzing world files (sim_bridge.world_config): shipped worlds with fields replaced by hostile
values (non-finite, huge, wrong types, deleted), written as YAML and loaded. Property: the
loader returns a world a robot can start in, or raises WorldConfigError naming the file and a
field; nothing else escapes. Pure: no pybullet, no rclpy."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzz_values import VALUES, mutated
from sim_bridge.world_config import WORLDS_DIR, WorldConfig, WorldConfigError, free_start_fraction, load_world

BASES = {name: yaml.safe_load((WORLDS_DIR / f"{name}.yaml").read_text()) for name in ("test_map", "train")}
_TMP = Path(tempfile.mkdtemp(prefix="fuzz_world_"))


def _finite_numbers(cfg: WorldConfig) -> bool:
    def walk(v):
        if isinstance(v, float):
            return math.isfinite(v)
        if isinstance(v, (tuple, list)):
            return all(walk(x) for x in v)
        if hasattr(v, "__dataclass_fields__"):
            return all(walk(getattr(v, f)) for f in v.__dataclass_fields__)
        return True
    return walk(cfg)


def _load(doc) -> tuple[Path, object]:
    path = _TMP / "world.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    try:
        return path, load_world(path)
    except WorldConfigError as e:
        return path, e


def _check(path: Path, result) -> None:
    if isinstance(result, WorldConfigError):
        msg = str(result)
        assert msg.startswith(f"{path}: "), msg  # names the file
        assert "field '" in msg or "cannot be read" in msg or "not valid YAML" in msg, msg  # and the field
        assert "\n" not in msg
    else:
        assert isinstance(result, WorldConfig)
        assert _finite_numbers(result), result
        assert free_start_fraction(result) > 0.0  # a robot can be placed


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(BASES)), st.data())
def test_mutated_world_files_load_or_are_refused_by_name(base, data):
    path, result = _load(mutated(BASES[base], data.draw))
    _check(path, result)


@settings(max_examples=60, deadline=None)
@given(VALUES)
def test_any_yaml_document_is_a_world_or_a_named_refusal(doc):
    path, result = _load(doc)
    _check(path, result)


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_are_a_world_or_a_named_refusal(raw):
    path = _TMP / "raw.yaml"
    path.write_bytes(raw)
    try:
        result = load_world(path)
    except WorldConfigError as e:
        result = e
    _check(path, result)


def test_a_field_name_with_a_newline_is_refused_in_one_line():
    # found by the fuzzer: an unknown top-level key "\n" was echoed into the message as is
    doc = dict(BASES["test_map"])
    doc["\n"] = 1
    path, result = _load(doc)
    assert isinstance(result, WorldConfigError) and "field '\\n'" in str(result)
    _check(path, result)
