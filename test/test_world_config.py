"""World files (sim_bridge.world_config): the shipped worlds load, and every malformed file
fails with a message that names the file, the field and the offending value. Pure: no rclpy.
"""

from __future__ import annotations

import math

import pytest

from sim_bridge.world_config import WORLDS_DIR, WorldConfigError, load_world, parse_world

ARENA = "arena: {x: [-5, 5], y: [-5, 5]}\n"


def test_shipped_worlds_load():
    tm, dyn, train = load_world("test_map"), load_world("test_map_dynamic"), load_world("train")
    assert [g.name for g in tm.goals] == ["G1", "G2", "G3", "G4", "G5"]
    assert tm.moving.count == 0 and dyn.moving.count == 4
    assert (tm.boxes, tm.cylinders, tm.goals) == (dyn.boxes, dyn.cylinders, dyn.goals)  # same map
    assert train.randomised and not tm.randomised
    for c in (tm, dyn, train):
        assert c.laser.beams == 180 and c.laser.fov == pytest.approx(math.pi) and c.dt == 0.1
        assert c.moving.speed_max < c.robot.v_max
    assert load_world(WORLDS_DIR / "test_map.yaml") == tm  # by path as well as by name


@pytest.mark.parametrize("body,field,value", [
    (ARENA + "laser: {beams: fifty}\n", "laser.beams", "'fifty'"),
    (ARENA + "laser: {beams: 180.5}\n", "laser.beams", "180.5"),
    (ARENA + "robot: {radius: -0.2}\n", "robot.radius", "-0.2"),
    (ARENA + "laser: {range_min: 8.0, range_max: 7.0}\n", "laser.range_min", "8.0"),
    (ARENA + "dt: .nan\n", "dt", "nan"),
    (ARENA + "moving_obstacles: {count: 2, speed_max: 0.9}\n", "moving_obstacles.speed_max", "0.9"),
    (ARENA + "obstacles:\n  - {type: pyramid, x: 0, y: 0}\n", "obstacles[0].type", "'pyramid'"),
    (ARENA + "obstacles:\n  - {type: box, x: 0, y: 0, size: [1, -2]}\n", "obstacles[0].size", "[1, -2]"),
    (ARENA + "obstacles:\n  - {type: cylinder, x: 1, y: true, radius: 0.3}\n", "obstacles[0].y", "True"),
    (ARENA + "goals:\n  - {name: G1, x: 9.0, y: 0.0}\n", "goals[0]", "(9.0, 0.0)"),
    (ARENA + "goals:\n  - {name: A, x: 1, y: 1}\n  - {name: A, x: 2, y: 2}\n", "goals", "['A', 'A']"),
    (ARENA + "start_yaw: [1.0, -1.0]\n", "start_yaw", "[1.0, -1.0]"),
    (ARENA + "colour: red\n", "colour", "unknown field"),
    ("arena: {x: [5, -5], y: [-5, 5]}\n", "arena.x", "[5, -5]"),
    ("arena: {x: [-5, 5], y: [2, 2]}\n", "arena", "y=[2, 2]"),
    # non-finite and huge numbers in regions, pairs and sizes
    ("arena: {x: [-.inf, 5], y: [-5, 5]}\n", "arena.x", "[-inf, 5]"),
    ("arena: {x: [-5, 5], y: [.nan, 5]}\n", "arena.y", "[nan, 5]"),
    ("arena: {x: [-5, 1e400], y: [-5, 5]}\n", "arena.x", "1e400"),
    ("arena: {x: [-5, 100000000], y: [-5, 5]}\n", "arena.x", "100000000"),
    (ARENA + "start_region: {x: [-4, .inf], y: [-1, 1]}\n", "start_region.x", "inf"),
    (ARENA + "start_yaw: [-.inf, .inf]\n", "start_yaw", "[-inf, inf]"),
    (ARENA + "random_goal_distance: [1.0, .nan]\n", "random_goal_distance", "nan"),
    (ARENA + "obstacles:\n  - {type: box, x: 0, y: 0, size: [1, .inf]}\n", "obstacles[0].size", "inf"),
    (ARENA + "obstacles:\n  - {type: cylinder, x: .nan, y: 0, radius: 0.3}\n", "obstacles[0].x", "nan"),
    (ARENA + "goals:\n  - {name: G1, x: 1, y: -.inf}\n", "goals[0].y", "-inf"),
    (ARENA + "seed: 1" + "0" * 400 + "\n", "seed", "must be finite"),
    (ARENA + "random_obstacles: {count_min: 5, count_max: 2}\n", "random_obstacles.count_min", "got 5"),
    (ARENA + "1: 2\n", "1", "unknown field"),
    # a start region no robot can be placed in
    (ARENA + "start_region: {x: [-4, -3.8], y: [0, 1]}\n", "start_region", "x=[-4, -3.8]"),
    (ARENA + "start_region: {x: [-6, -3], y: [0, 1]}\n", "start_region", "x=[-6, -3]"),
    (ARENA + "start_region: {x: [-4.9, -4.6], y: [-4.9, -4.6]}\n", "start_region", "x=[-4.9, -4.6]"),
    (ARENA + "start_region: {x: [0, 2], y: [0, 2]}\nobstacles:\n  - {type: box, x: 1, y: 1, size: [3, 3]}\n",
     "start_region", "no robot of radius 0.2 fits"),
    ("arena: {x: [-1, 1], y: [-1, 1]}\nobstacles:\n  - {type: cylinder, x: 0, y: 0, radius: 1.0}\n",
     "arena", "no robot of radius 0.2 fits"),
    ("name: nowhere\n", "arena", "is required"),
])
def test_bad_field_names_file_field_and_value(tmp_path, body, field, value):
    path = tmp_path / "bad_world.yaml"
    path.write_text(body)
    with pytest.raises(WorldConfigError) as e:
        load_world(path)
    msg = str(e.value)
    assert str(path) in msg and f"'{field}'" in msg and value in msg, msg
    assert "\n" not in msg  # one line


def test_missing_file_and_bad_yaml_name_the_file(tmp_path):
    with pytest.raises(WorldConfigError, match="world file not found.*test_map"):
        load_world(tmp_path / "absent.yaml")
    with pytest.raises(WorldConfigError, match="shipped worlds"):
        load_world("no_such_world")
    bad = tmp_path / "broken.yaml"
    bad.write_text("arena: {x: [-5, 5]\n")
    with pytest.raises(WorldConfigError, match=f"{bad}: not valid YAML"):
        load_world(bad)


def test_unreadable_file_names_the_file(tmp_path):
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"name: caf\xe9\n" + ARENA.encode())
    with pytest.raises(WorldConfigError, match=f"{bad}: cannot be read"):
        load_world(bad)


def test_free_start_fraction_sees_obstacles():
    from sim_bridge.world_config import free_start_fraction

    tm = load_world("test_map")
    assert free_start_fraction(tm) > 0.5
    open_cfg = parse_world({"arena": {"x": [-5, 5], "y": [-5, 5]}, "start_region": {"x": [0, 2], "y": [0, 2]}})
    half = parse_world({"arena": {"x": [-5, 5], "y": [-5, 5]}, "start_region": {"x": [0, 2], "y": [0, 2]},
                        "obstacles": [{"type": "box", "x": 0.0, "y": 1.0, "size": [2.0, 4.0]}]})
    assert free_start_fraction(open_cfg) == 1.0
    # the box covers x < 1; the robot needs 0.5 m more: free where x >= 1.5 of the drawn [0.2, 1.8]
    assert free_start_fraction(half) == pytest.approx(0.3 / 1.6, abs=0.02)


def test_parse_world_defaults_and_with_moving():
    cfg = parse_world({"arena": {"x": [-1, 1], "y": [-2, 2]}}, "mem.yaml")
    assert cfg.name == "mem" and cfg.robot.radius == 0.2 and cfg.laser.range_max == 7.0
    assert cfg.with_moving(3).moving.count == 3 and cfg.moving.count == 0
    assert cfg.arena.contains(0.5, -1.5) and not cfg.arena.contains(1.5, 0.0)


@pytest.mark.parametrize("extra,field", [
    ("start_region: {x: [-4, -3.8], y: [0, 1]}\n", "start_region"),  # narrower than the robot
    ("start_region: {x: [-4, .inf], y: [-1, 1]}\n", "start_region.x"),
])
def test_sim_node_refuses_a_bad_world_in_one_line(ros, extra, field):
    """Before: sim_node died with a traceback (no free start position; non-finite region)."""
    path = ros.tmp / "bad_world.yaml"
    path.write_text(ARENA + extra)
    p = ros.start("sim_node", "--ros-args", "-p", f"world:={path}")
    assert p.proc.wait(120) == 2, p.output()
    out = p.output()
    assert "Traceback" not in out and str(path) in out and f"field '{field}'" in out, out
