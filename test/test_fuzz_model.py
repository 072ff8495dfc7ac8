"""Fuzzing model checkpoints (gr_drl_ros.core.td3.load_policy): a small real checkpoint whose
state dicts get non-finite entries, tensors of the wrong kind or shape, or other objects in
place of tensors. Property: load_policy refuses it with ModelLoadError naming the file (and,
for a non-finite weight, the tensor), or returns a policy whose outputs are finite."""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import TD3, ModelLoadError, TD3Config, load_policy

SPEC = StateSpec()
BASE = TD3(SPEC, TD3Config(hidden1=8, hidden2=8), seed=0).checkpoint()
KEYS = [(net, k) for net in ("actor", "critic") for k in BASE[net]]
_TMP = Path(tempfile.mkdtemp(prefix="fuzz_model_"))
STATES = np.random.default_rng(0).random((4, SPEC.dim)).astype(np.float32)

NON_FINITE = st.sampled_from([float("nan"), float("inf"), float("-inf")])
REPLACEMENTS = st.one_of(
    st.integers(-5, 5), st.text(max_size=5), st.none(), st.lists(st.floats(), max_size=3),
    st.just(torch.zeros(3, dtype=torch.int64)), st.just(torch.zeros(2, 2)), st.just(torch.tensor(float("nan"))))


def _save(ck) -> Path:
    path = _TMP / "m.pt"
    torch.save(ck, path)
    return path


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(KEYS), st.integers(0, 10**6), NON_FINITE), min_size=1, max_size=4))
def test_non_finite_weights_are_refused_naming_the_tensor(hits):
    ck = copy.deepcopy(BASE)
    for (net, key), idx, value in hits:
        flat = ck[net][key].view(-1)
        flat[idx % flat.numel()] = value
    path = _save(ck)
    try:
        load_policy(path)
    except ModelLoadError as e:
        msg = str(e)
        assert str(path) in msg and "non-finite" in msg
        assert any(f"{net}.{key}" in msg for (net, key), _, _ in hits), msg
    else:
        raise AssertionError("a checkpoint with non-finite weights was accepted")


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(KEYS), REPLACEMENTS)
def test_wrong_entries_are_refused_or_harmless(where, value):
    net, key = where
    ck = copy.deepcopy(BASE)
    ck[net][key] = value
    path = _save(ck)
    try:
        pol = load_policy(path)
    except ModelLoadError as e:
        assert str(path) in str(e)
    else:
        out = pol.act(STATES)
        assert np.isfinite(out).all()
        q = pol.critic.q_min(torch.as_tensor(STATES), torch.as_tensor(out))
        assert torch.isfinite(q).all()


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["td3", "action_dim", "state_spec", "extra", "actor", "critic"]),
       st.one_of(REPLACEMENTS, st.dictionaries(st.text(max_size=6), st.integers(-10**9, 10**9), max_size=3)))
def test_wrong_top_level_fields_are_refused_or_harmless(field, value):
    ck = copy.deepcopy(BASE)
    ck[field] = value
    path = _save(ck)
    try:
        load_policy(path)
    except ModelLoadError as e:
        assert str(path) in str(e)
