"""The honest protocol: no evaluation map (``test_map*``, ``eval_*``) and no evaluation goal
set appears in training or in checkpoint selection, in the default training configuration,
in the generated training worlds, in the shipped checkpoints' metadata, or in the model card."""

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from gr_drl_ros.core.td3 import TD3Config, load_policy
from gr_drl_ros.training.train import (FAMILY, TrainConfig, check_protocol, config_from_dict, evaluation_maps,
                                       is_evaluation_map)
from sim_bridge.world_config import WORLDS_DIR, load_world
from sim_bridge.world_family import KINDS, VALIDATION_SEED0, generate_world, validation_worlds

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
#: a checkpoint trained before the protocol, kept as an observed agent of the evaluations; never
#: the recogniser's model (see models/README.md). Older ones live in models/legacy/, which no
#: glob of this test or of the install reads.
LEGACY = {"gr_drl_td3_seed1.pt"}


def _eval_goal_sets() -> dict[str, set[tuple[float, float]]]:
    return {m: {(round(g.x, 3), round(g.y, 3)) for g in load_world(m).goals} for m in evaluation_maps()}


def _eval_layouts() -> dict[str, set]:
    return {m: set(load_world(m).boxes) | set(load_world(m).cylinders) for m in evaluation_maps()}


def test_the_evaluation_maps_are_found():
    maps = evaluation_maps()
    assert "test_map" in maps and "test_map_dynamic" in maps
    assert all(is_evaluation_map(m) for m in maps)
    assert sorted(p.stem for p in WORLDS_DIR.glob("eval_*.yaml")) == [m for m in maps if m.startswith("eval_")]


def _assert_clean(worlds, selection):
    goal_sets = _eval_goal_sets()
    for w in list(worlds) + list(selection):
        assert not is_evaluation_map(w), f"evaluation map {w} in training or selection"
        if w == FAMILY or w.startswith(FAMILY):
            continue
        cfg = load_world(w)  # a training world file: it must not carry an evaluation goal set
        goals = {(round(g.x, 3), round(g.y, 3)) for g in cfg.goals}
        for m, gs in goal_sets.items():
            assert not (goals and goals <= gs), f"world {w} uses the goal set of evaluation map {m}"


def test_default_training_configuration_holds_no_evaluation_map():
    cfg = TrainConfig()
    _assert_clean([w for w, _ in cfg.worlds], cfg.eval_worlds)
    check_protocol(cfg)


@pytest.mark.parametrize("field", ["worlds", "eval_worlds"])
@pytest.mark.parametrize("world", ["test_map", "test_map_dynamic", "eval_corridor", "sim_bridge/worlds/test_map.yaml"])
def test_training_refuses_evaluation_maps(field, world):
    value = [[world, 1.0]] if field == "worlds" else [world]
    with pytest.raises(ValueError, match="evaluation map"):
        check_protocol(config_from_dict({field: value}))
    with pytest.raises(ValueError, match="evaluation map"):
        from gr_drl_ros.training.train import train

        train(config_from_dict({field: value, "total_steps": 10}), "/nonexistent-not-created", progress=False)


def test_generated_training_worlds_are_not_evaluation_maps():
    layouts = _eval_layouts()
    for seed in range(60):
        for kind in KINDS:
            w = generate_world(seed, kind)
            assert not w.goals, "family worlds draw their goals; they carry no fixed goal set"
            assert not is_evaluation_map(w.name)
            obstacles = set(w.boxes) | set(w.cylinders)
            for m, lay in layouts.items():
                assert not (lay and lay <= obstacles), f"{w.name} contains the layout of {m}"


def test_every_kind_builds_for_many_seeds_with_its_walls_inside_the_arena():
    for seed in range(0, 3_000_000_000, 1_499_777):  # 2,001 seeds over the whole training range
        for kind in KINDS:
            w = generate_world(seed, kind)
            a = w.arena
            for b in w.boxes:
                assert a.x_min - 1e-9 <= b.x <= a.x_max + 1e-9 and a.y_min - 1e-9 <= b.y <= a.y_max + 1e-9, w.name


def test_validation_layouts_come_from_their_own_seeds():
    # training draws layout seeds below VALIDATION_SEED0 (NavEnv.reset); selection uses these
    for w in validation_worlds(8):
        assert int(w.source.rsplit(":", 1)[1]) >= VALIDATION_SEED0


SHIPPED = sorted(p.name for p in MODELS.glob("*.pt") if p.name not in LEGACY)


def _td3_of(tc: dict) -> dict:
    """The TD3 fields of a checkpoint's train_config (nested, or flat in older files)."""
    return tc["td3"] if "td3" in tc else {k: tc[k] for k in TD3Config.__dataclass_fields__}


def test_the_recognisers_model_is_shipped():
    assert "gr_drl_td3.pt" in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_checkpoints_were_trained_and_selected_on_training_worlds_only(name):
    extra = load_policy(MODELS / name).extra
    tc = extra.get("train_config")
    assert tc, f"{name}: no training configuration in its metadata"
    worlds = [w for w, _ in tc["worlds"]]
    selection = list(tc["eval_worlds"]) + list(extra.get("selection", {}).get("eval_worlds", []))
    selection += [e["world"] for e in extra.get("eval", [])]
    _assert_clean(worlds, [s for s in selection if not s.startswith("family_validation")])
    blob = json.dumps(extra)
    for m in evaluation_maps():
        assert m not in blob, f"{name}: its metadata names evaluation map {m}"


def _card_metadata() -> dict[str, dict]:
    text = (MODELS / "README.md").read_text()
    blocks = [yaml.safe_load(b) for b in re.findall(r"```yaml model-card\n(.*?)```", text, re.S)]
    assert blocks, "models/README.md has no ```yaml model-card block"
    return {b["file"]: b for b in blocks}


def test_model_card_describes_every_shipped_checkpoint_as_its_metadata_says():
    cards = _card_metadata()
    assert set(SHIPPED) <= set(cards), f"no model-card block for {sorted(set(SHIPPED) - set(cards))}"
    for name, meta in cards.items():
        tc = load_policy(MODELS / name).extra["train_config"]
        assert meta["training_worlds"] == [w for w, _ in tc["worlds"]], name
        assert meta["selection_worlds"] == list(tc["eval_worlds"]), name
        assert meta["seed"] == tc["seed"], name
        assert meta["td3"] == _td3_of(tc), name
        assert meta["reward"] == load_policy(MODELS / name).extra["reward"], name


@pytest.mark.parametrize("name", SHIPPED)
def test_model_card_training_and_selection_hold_no_evaluation_map(name):
    meta = _card_metadata()[name]
    _assert_clean(meta["training_worlds"], [s for s in meta["selection_worlds"] if s != "family_validation"])
    for m in evaluation_maps():
        assert m not in meta["command"], f"the training command of {name} names evaluation map {m}"


def test_train_config_holds_a_td3_config():
    cfg = TrainConfig()
    assert isinstance(cfg.td3, TD3Config)
    assert config_from_dict({"hidden1": 64}).td3.hidden1 == 64  # flat form of older files
    assert config_from_dict({"td3": {"batch_size": 64}}).td3.batch_size == 64
    assert config_from_dict({"reward_turn": 0.3}).reward.turn == 0.3
    with pytest.raises(ValueError, match="hiden1"):
        config_from_dict({"td3": {"hiden1": 3}})
    with pytest.raises(ValueError, match="total_stepz"):
        config_from_dict({"total_stepz": 3})
    assert replace(cfg, seed=3).td3 == cfg.td3
