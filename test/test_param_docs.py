"""One source of parameter defaults: the ParamSpec tables, the docs written from them, and the
nodes declaring from them.

- the README's tables and the params files' comments are what ``param_docs`` writes (the
  check that keeps them from drifting), and a stale or wrong copy is named;
- the new ParamSpec rules (choices, NaN, open bounds, double arrays) accept exactly what they say;
- one default world: the simulator, the navigator and the recogniser's default goals agree with
  ``stack.DEFAULT_WORLD``; the recogniser's table reads the core's defaults;
- (ros) each node declares exactly its table, with the table's read-only flags and ranges.
"""

from __future__ import annotations

import math
import shutil

import pytest

from gr_drl_ros import paths
from gr_drl_ros.nodes import param_docs
from gr_drl_ros.nodes.params import ParameterError, ParamSpec, check, descriptor
from gr_drl_ros.nodes.stack import DEFAULT_WORLD

REPO = paths.SOURCE_ROOT


def test_readme_tables_and_params_file_comments_are_up_to_date(capsys):
    code = param_docs.main(["--check"])
    assert code == 0, capsys.readouterr().err


@pytest.fixture
def checkout(tmp_path):
    """A copy of the README and config/ to break."""
    shutil.copy(REPO / "README.md", tmp_path / "README.md")
    shutil.copytree(REPO / "config", tmp_path / "config")
    return tmp_path


def test_a_stale_readme_row_or_comment_is_named_and_write_repairs_it(checkout, capsys):
    readme = checkout / "README.md"
    good = readme.read_text()
    readme.write_text(good.replace("| `cmd_timeout` | double | `0.5` |", "| `cmd_timeout` | double | `0.7` |"))
    sim = checkout / "config" / "sim_node.yaml"
    sim.write_text(sim.read_text().replace("# sim seconds per wall second", "# wall seconds per sim second"))
    assert param_docs.main(["--check", "--root", str(checkout)]) == 1
    err = capsys.readouterr().err
    assert "README.md" in err and "config/sim_node.yaml" in err and "config/recognizer.yaml" not in err
    assert param_docs.main(["--write", "--root", str(checkout)]) == 0
    assert readme.read_text() == good
    assert param_docs.main(["--check", "--root", str(checkout)]) == 0


def test_a_missing_marker_an_unknown_key_and_a_refused_value_are_problems(checkout, capsys):
    readme = checkout / "README.md"
    readme.write_text(readme.read_text().replace("<!-- params:navigator_node -->", ""))
    rec = checkout / "config" / "recognizer.yaml"
    rec.write_text(rec.read_text().replace("    noise: none", "    noise: pink\n    colour: blue"))
    assert param_docs.main(["--check", "--root", str(checkout)]) == 1
    err = capsys.readouterr().err
    assert "<!-- params:navigator_node -->" in err
    assert "'colour' is not a parameter of this node" in err
    assert "config/recognizer.yaml: noise: got 'pink'; allowed: one of none, gaussian" in err
    # --write does not paper over a problem either
    assert param_docs.main(["--write", "--root", str(checkout)]) == 1


def test_every_table_row_is_in_the_readme_once():
    text = (REPO / "README.md").read_text()
    for node, *_ in param_docs.TABLES:
        start = text.index(f"<!-- params:{node} -->")
        block = text[start:text.index(param_docs.END_MARK, start)]
        names = [line.split("`")[1] for line in block.splitlines() if line.startswith("| `")]
        assert names == [s.name for s in param_docs.table(node)], node


@pytest.mark.parametrize("spec, good, bad", [
    (ParamSpec("m", "a", "", choices=("a", "b")), ["a", "b"], ["c", "", 1]),
    (ParamSpec("c", ("x",), "", type=list, choices=("x", "y")), [[], ["x", "y"], ("y",)], [["z"], "x", [1]]),
    (ParamSpec("g", (), "", type=list, item=float), [[], [1, 2.5], (0.0,)], [[math.nan], [True], ["1"], [math.inf]]),
    (ParamSpec("x", math.nan, "", nan=True), [math.nan, 0.0, -3], [math.inf, "1", None]),
    (ParamSpec("p", 1.0, "", lo=0.0, hi=1.0, lo_open=True), [1.0, 1e-9, 0.5], [0.0, -0.1, 1.1, math.nan]),
])
def test_new_rules_accept_exactly_what_they_say(spec, good, bad):
    for v in good:
        check(spec, v)
    for v in bad:
        with pytest.raises(ParameterError) as e:
            check(spec, v)
        assert str(e.value).startswith(f"parameter {spec.name}: got ") and str(e.value).endswith(spec.allowed())
    assert check(ParamSpec("g", (), "", type=list, item=float), [1, 2]) == (1.0, 2.0)


def test_allowed_words_and_range_column():
    p = ParamSpec("p", 1.0, "", lo=0.0, hi=1.0, lo_open=True)
    assert p.allowed() == "a finite number in (0, 1]" and param_docs.range_text(p) == "(0, 1]"
    s = ParamSpec("s", 0, "", lo=0, hi=2**31 - 1)
    assert s.allowed() == "an integer in [0, 2^31-1]" and param_docs.range_text(s) == "0 .. 2^31-1"
    t = ParamSpec("t", 10.0, "", lo=1e-6, hi=1e6, range_note="units of the measure")
    assert param_docs.range_text(t) == "1e-6 .. 1e6; units of the measure"
    assert ParamSpec("x", math.nan, "", nan=True).allowed() == "a finite number or NaN"
    assert param_docs.range_text(ParamSpec("m", "a", "", choices=("a", "b"))) == "`a`, `b`"


def test_descriptors_carry_the_table():
    from rcl_interfaces.msg import ParameterType

    from gr_drl_ros.nodes.recognizer_params import SPEC

    d = descriptor(SPEC["filter_seed"])
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (0, 2**31 - 1) and not d.read_only
    d = descriptor(SPEC["observability"])
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 1.0)
    assert descriptor(SPEC["goals"]).type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert descriptor(SPEC["noise_channels"]).type == ParameterType.PARAMETER_STRING_ARRAY
    assert descriptor(SPEC["prior"]).dynamic_typing and descriptor(SPEC["model"]).read_only
    assert descriptor(SPEC["measure"]).additional_constraints.startswith("one of maxutil, advantage, likelihood")


def test_one_default_world_and_the_cores_defaults():
    from gr_drl_ros.core.filters import FilterConfig
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.nodes import navigator_params, recognizer_params, sim_params
    from sim_bridge.world_config import load_world

    assert sim_params.DEFAULTS["world"] == DEFAULT_WORLD
    assert {s.name: s.default for s in navigator_params.SPECS}["world"] == DEFAULT_WORLD
    world = load_world(DEFAULT_WORLD)
    rec = recognizer_params.SPEC
    assert rec["goal_ids"].default == tuple(g.name for g in world.goals)
    assert rec["goals"].default == tuple(v for g in world.goals for v in (g.x, g.y))
    r, f = RecognizerConfig(), FilterConfig()
    for name in ("measure", "temperature", "forgetting", "sigma", "critic_head", "score_floor", "scan_denoise",
                 "hold_below", "distance_weight"):
        assert rec[name].default == getattr(r, name), name
    assert (rec["observability"].default, rec["filter_mode"].default, rec["noise"].default, rec["snr_db"].default) \
        == (f.observability, f.mode, f.noise, f.snr_db)
    for spec in (*sim_params.SPECS, *navigator_params.SPECS, *recognizer_params.SPECS):
        if not spec.rclpy:
            check(spec, spec.default)  # every default passes its own rule


@pytest.mark.parametrize("node", ["sim_node", "navigator_node", "recognizer_node"])
def test_each_node_declares_its_table(ros, node):
    import importlib

    module = importlib.import_module(f"gr_drl_ros.nodes.{node}")
    cls = {"sim_node": "SimNode", "navigator_node": "NavigatorNode", "recognizer_node": "RecognizerNode"}[node]
    n = getattr(module, cls)(context=ros.context)
    try:
        specs = [s for s in param_docs.table(node) if not s.rclpy]
        declared = set(n._parameters) - {"use_sim_time", "start_type_description_service"}
        assert declared == {s.name for s in specs}
        for spec, d in zip(specs, n.describe_parameters([s.name for s in specs])):
            assert d.read_only == spec.read_only and d.description == spec.description, spec.name
            if spec.lo is not None and spec.hi is not None:
                r = (d.integer_range or d.floating_point_range)[0]
                assert (r.from_value, r.to_value) == (spec.lo, spec.hi), spec.name
            value = n.get_parameter(spec.name).value
            want = spec.default
            if isinstance(want, float) and math.isnan(want):
                assert math.isnan(value), spec.name
            else:
                assert (tuple(value) if isinstance(value, list) else value) == want, spec.name
    finally:
        if node == "sim_node":
            n.world.close()
        n.destroy_node()


def test_evaluator_and_demo_flags_take_the_nodes_defaults_and_refusals(capsys):
    """The recogniser flags of ``evaluate bag``/``calibrate``/``sweep`` and ``demo`` come from
    recognizer_node's table: its defaults, and a bad value is refused in check()'s words."""
    from gr_drl_ros import demo
    from gr_drl_ros.evaluation import bag as bag_eval
    from gr_drl_ros.evaluation import calibrate, cli
    from gr_drl_ros.nodes.recognizer_params import SPEC

    ap, flags = bag_eval.build_parser()
    args = ap.parse_args(["some_bag"])
    flags.check(args)
    for name in bag_eval.RECOGNIZER_FLAGS:
        assert getattr(args, name) == SPEC[name].default, name
    assert (args.observability, args.mode, args.seed) == (1.0, "sampling", 0)
    assert "one of auto, q1, min" in ap.format_help()
    assert bag_eval.main(["some_bag", "--sigma", "-1"]) == 2
    assert "evaluate bag: --sigma: got -1.0; allowed: a finite number in [0.001, 10]" in capsys.readouterr().err
    assert bag_eval.main(["some_bag", "--mode", "burst"]) == 2
    assert "--mode: got 'burst'; allowed: one of sampling, failure" in capsys.readouterr().err
    assert calibrate.main(["some_bag", "--measure", "kl"]) == 2
    assert "evaluate calibrate: --measure: got 'kl'; allowed: one of maxutil" in capsys.readouterr().err
    parser, flags = cli.build_parser()
    args = parser.parse_args(["sweep"])
    flags.check(args)
    assert (args.critic_head, args.scan_denoise, args.score_floor) == (None, None, SPEC["score_floor"].default)
    with pytest.raises(SystemExit):
        demo.parse_args(["--observability", "0"])
    assert "--observability: got 0.0; allowed: a finite number in (0, 1]" in capsys.readouterr().err
    a = demo.parse_args([])
    assert (a.noise, a.snr_db, a.observability, a.filter_mode, a.temperature) == \
        (SPEC["noise"].default, SPEC["snr_db"].default, 1.0, SPEC["filter_mode"].default, None)
