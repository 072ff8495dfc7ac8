"""The world (sim_bridge.world): kinematics, laser, collisions, determinism, moving obstacles,
and a pinned reference of seeded trajectories.

The reference digests below were computed with the world code as it was before it was optimised
(commit 25cec13); the optimised code must reproduce them to 1e-9 (a TD3 policy is trained on it).
Pure tests: no rclpy.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from sim_bridge.world import World, unicycle_step, wrap_angle
from sim_bridge.world_config import Box, Cylinder, Region, WorldConfig, load_world

#: beams sampled by the digest
BEAMS = [0, 30, 60, 89, 90, 120, 150, 179]
#: case -> (world, seed, block_on_collision, start, moving_count)
CASES = {
    "static_block": ("test_map", 0, True, None, None),
    "dynamic_block": ("test_map_dynamic", 3, True, None, None),
    "dynamic_wall": ("test_map_dynamic", 5, True, (-1.5, 0.0, 0.0), None),
    "train_free": ("train", 7, False, None, 4),
    "train_block": ("train", 11, True, None, 2),
}
STEPS = 80

#: digests of the seeded trajectories, computed before the world was optimised
REFERENCE = {
    'static_block': {
        'reset': [-3.8452153250714183, -0.36834125797780753, -0.4590264760638054],
        'goal': 'G1',
        'pose_w': [-8233.334914757534, -2981.60208605953, -1601.1695876351396],
        'last': [-2.162207794890822, -1.1162222575028637, -0.7506368417725859],
        'collided': [66, 68, 70, 75, 76, 77, 78],
        'blocked': [66, 68, 70, 75, 76, 77, 78],
        'moving_w': 0,
        'scan_w': 1273296.8917749086,
        'scan_inf': 1927,
        'beams_w': 198267.77465385848,
        'boxes': 4,
        'cylinders': 3,
    },
    'dynamic_block': {
        'reset': [-4.06574033314255, -0.4211031894462405, 0.3012744652063968],
        'goal': 'G5',
        'pose_w': [-9266.8313406562, -2766.6238463861955, -1762.7807827104948],
        'last': [-2.2774290678814237, -1.2109898739319818, -0.7767485275891985],
        'collided': [76, 78, 79],
        'blocked': [76, 78, 79],
        'moving_w': 96648.79233930178,
        'scan_w': 1564478.9895969767,
        'scan_inf': 1445,
        'beams_w': 259031.11077488464,
        'boxes': 4,
        'cylinders': 3,
    },
    'dynamic_wall': {
        'reset': [-1.5, 0.0, 0.0],
        'goal': 'G4',
        'pose_w': [-2457.9999999999995, 0.0, 0.0],
        'last': [-0.7499999999999993, 0.0, 0.0],
        'collided': [15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63, 64, 65, 66, 67, 68, 69, 70, 71, 72, 73, 74, 75, 76, 77, 78, 79],
        'blocked': [15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63, 64, 65, 66, 67, 68, 69, 70, 71, 72, 73, 74, 75, 76, 77, 78, 79],
        'moving_w': 7944.127956927576,
        'scan_w': 842398.8730891906,
        'scan_inf': 0,
        'beams_w': 180496.2681670299,
        'boxes': 4,
        'cylinders': 3,
    },
    'train_free': {
        'reset': [1.3412848026482518, 2.3210010946738286, -2.5667088121861585],
        'goal': 'random',
        'pose_w': [1378.2818046672764, 4835.624378836501, -7197.443137313405],
        'last': [0.054027193053404775, 1.0129889642423988, -1.7556637918591491],
        'collided': [],
        'blocked': [],
        'moving_w': 55350.685319897784,
        'scan_w': 2114975.8239054023,
        'scan_inf': 2324,
        'beams_w': 369590.9259862634,
        'boxes': 3,
        'cylinders': 5,
    },
    'train_block': {
        'reset': [0.11887020943833981, 3.040669785308717, 0.3083490083100373],
        'goal': 'random',
        'pose_w': [4296.745344718906, 9916.527306742913, -629.4097016038045],
        'last': [2.0168581734005278, 2.925381702944847, 0.024425711116801807],
        'collided': [],
        'blocked': [],
        'moving_w': 16453.554059078364,
        'scan_w': 1586808.389052716,
        'scan_inf': 3078,
        'beams_w': 345058.08641327865,
        'boxes': 1,
        'cylinders': 2,
    },
}


def _run_case(name, seed, block, start, moving):
    """The seeded drive the reference was computed from: 80 random commands (some beyond the
    limits, some reversing), or full speed ahead into the central box for ``dynamic_wall``."""
    w = World(load_world(name), seed=seed, block_on_collision=block)
    try:
        w.reset(start=start, moving_count=moving)
        rng = np.random.default_rng(1234 + seed)
        reset_pose, goal = list(w.pose), w.goal.name
        poses, col, blk, moving_xy, ssum, sinf, beams = [], [], [], [], [], [], []
        for _ in range(STEPS):
            v, om = rng.uniform(-0.1, 0.7), rng.uniform(-1.3, 1.3)
            if start is not None:
                v, om = 0.5, 0.0
            r = w.step(v, om)
            s = w.scan()
            fin = np.isfinite(s)
            poses.append(w.pose)
            col.append(r.collided)
            blk.append(r.blocked)
            moving_xy.append(w.moving_xy.ravel().tolist())
            ssum.append(float(s[fin].sum()))
            sinf.append(int((~fin).sum()))
            beams.append([float(s[i]) for i in BEAMS])
        return {
            "reset": reset_pose, "goal": goal,
            "pose_w": [sum((k + 1) * p[i] for k, p in enumerate(poses)) for i in range(3)],
            "last": list(poses[-1]),
            "collided": [k for k, c in enumerate(col) if c],
            "blocked": [k for k, b in enumerate(blk) if b],
            "moving_w": sum((k + 1) * sum((j + 1) * m for j, m in enumerate(mv)) for k, mv in enumerate(moving_xy)),
            "scan_w": sum((k + 1) * s for k, s in enumerate(ssum)),
            "scan_inf": sum(sinf),
            "beams_w": sum((k + 1) * sum((j + 1) * b for j, b in enumerate(bs) if math.isfinite(b))
                           for k, bs in enumerate(beams)),
            "boxes": len(w.boxes), "cylinders": len(w.cylinders),
        }
    finally:
        w.close()


#: total weight of each weighted sum, so that 1e-9 per entry is the tolerance of the sum
_WEIGHT = {"pose_w": STEPS * (STEPS + 1) / 2, "scan_w": STEPS * (STEPS + 1) / 2 * 180,
           "moving_w": STEPS * (STEPS + 1) / 2 * 36, "beams_w": STEPS * (STEPS + 1) / 2 * 36}


@pytest.mark.parametrize("case", list(CASES))
def test_seeded_trajectory_matches_reference(case):
    got, ref = _run_case(*CASES[case]), REFERENCE[case]
    assert got.keys() == ref.keys()
    for key, want in ref.items():
        have = got[key]
        if key in ("goal", "collided", "blocked", "scan_inf", "boxes", "cylinders"):
            assert have == want, (case, key)
            continue
        tol = 1e-9 * _WEIGHT.get(key, 1.0)
        np.testing.assert_allclose(have, want, rtol=0, atol=tol, err_msg=f"{case}.{key}")


def test_reference_cases_exercise_collisions_and_moving_obstacles():
    # the pinned cases must cover what the optimisation touched, else the pin proves little
    assert REFERENCE["dynamic_wall"]["blocked"] and REFERENCE["static_block"]["collided"]
    assert REFERENCE["dynamic_block"]["moving_w"] != 0 and REFERENCE["train_free"]["moving_w"] != 0
    assert REFERENCE["train_free"]["boxes"] + REFERENCE["train_free"]["cylinders"] > 4


# ---- kinematics -------------------------------------------------------------------------------


def _open_world(**kw) -> WorldConfig:
    return WorldConfig(name="open", arena=Region(-5.0, 5.0, -5.0, 5.0), **kw)


def test_straight_line_matches_closed_form():
    w = World(_open_world(), seed=0)
    try:
        w.reset(start=(-2.0, 1.0, 0.3), moving_count=0)
        for _ in range(20):
            assert not w.step(0.4, 0.0).collided
        t = 20 * 0.1
        assert w.pose == pytest.approx((-2.0 + 0.4 * t * math.cos(0.3), 1.0 + 0.4 * t * math.sin(0.3), 0.3),
                                       abs=1e-9)
        assert w.time == pytest.approx(t) and w.steps == 20 and (w.v, w.omega) == (0.4, 0.0)
    finally:
        w.close()


def test_circle_arc_matches_closed_form():
    v, om, yaw0 = 0.4, 0.5, -0.7
    w = World(_open_world(), seed=0)
    try:
        w.reset(start=(0.0, 0.0, yaw0), moving_count=0)
        r = v / om
        cx, cy = -r * math.sin(yaw0), r * math.cos(yaw0)  # centre of the turning circle
        for k in range(1, 41):
            w.step(v, om)
            t = 0.1 * k
            yaw = yaw0 + om * t
            x, y, th = w.pose
            assert (x, y) == pytest.approx((cx + r * math.sin(yaw), cy - r * math.cos(yaw)), abs=1e-9)
            assert math.hypot(x - cx, y - cy) == pytest.approx(r, abs=1e-9)
            assert th == pytest.approx(wrap_angle(yaw), abs=1e-9)
    finally:
        w.close()


def test_commands_are_clamped_to_the_limits():
    w = World(_open_world(), seed=0)
    try:
        w.reset(start=(0.0, 0.0, 0.0), moving_count=0)
        w.step(5.0, -9.0)
        assert (w.v, w.omega) == (0.5, -1.0)
        assert w.pose == pytest.approx(unicycle_step(0.0, 0.0, 0.0, 0.5, -1.0, 0.1), abs=1e-12)
        w.step(-1.0, 0.0)  # no reversing
        assert w.v == 0.0
    finally:
        w.close()


def test_wrap_angle_range():
    for a in np.linspace(-20, 20, 401):
        b = wrap_angle(float(a))
        assert -math.pi < b <= math.pi
        assert math.isclose(math.cos(b), math.cos(a), abs_tol=1e-9)
        assert math.isclose(math.sin(b), math.sin(a), abs_tol=1e-9)


# ---- laser ------------------------------------------------------------------------------------


def _expected_box_range(x, y, ang, walls_xmax=5.0, walls_ymax=5.0):
    """Distance along a ray from (x, y) at angle ``ang`` to the inside of the arena walls."""
    c, s = math.cos(ang), math.sin(ang)
    ts = []
    if c > 1e-12:
        ts.append((walls_xmax - x) / c)
    if c < -1e-12:
        ts.append((-walls_xmax - x) / c)
    if s > 1e-12:
        ts.append((walls_ymax - y) / s)
    if s < -1e-12:
        ts.append((-walls_ymax - y) / s)
    return min(ts)


def test_laser_sees_the_walls_at_known_distances():
    w = World(_open_world(), seed=0)
    try:
        w.reset(start=(2.0, 0.5, 0.0), moving_count=0)
        r = w.scan()
        lz = w.cfg.laser
        assert r.shape == (lz.beams,)
        assert w.beam_angles[0] == pytest.approx(-math.pi / 2) and w.beam_angles[-1] == pytest.approx(math.pi / 2)
        near_corner = 0
        for ang, got in zip(w.beam_angles, r):
            want = _expected_box_range(2.0, 0.5, float(ang))
            if want > lz.range_max + 1e-3:
                assert got == math.inf
            elif want < lz.range_max - 1e-3:
                # Bullet rounds box corners by its 4 cm collision margin: allow that near corners
                tol = 2e-3 if abs(got - want) < 2e-3 else 0.02
                near_corner += tol > 2e-3
                assert got == pytest.approx(want, abs=tol)
        assert near_corner <= 4
        # straight ahead: 3 m to the wall at x = 5 (the two central beams are +-0.5 deg)
        assert r[89] == pytest.approx(3.0 / math.cos(w.beam_angles[89]), abs=2e-3)
        assert r.min() >= lz.range_min
    finally:
        w.close()


def test_laser_sees_a_cylinder_at_its_position():
    cfg = _open_world(cylinders=(Cylinder(3.0, 1.0, 0.5),))
    w = World(cfg, seed=0)
    try:
        w.reset(start=(0.0, 1.0, 0.0), moving_count=0)
        r = w.scan()
        for i in (88, 89, 90, 91):
            a = float(w.beam_angles[i])
            # ray from (0, 1) at angle a against the circle at (3, 1), radius 0.5
            b = -3.0 * math.cos(a)
            want = -b - math.sqrt(b * b - (9.0 - 0.25))
            assert r[i] == pytest.approx(want, abs=1e-3)  # Bullet casts rays by GJK: sub-mm error
        assert r.min() == pytest.approx(2.5, abs=2e-3)
        # turning away: the cylinder leaves the field of view, the far wall is 5 m behind it
        w.reset(start=(0.0, 1.0, math.pi), moving_count=0)
        assert w.scan()[89] == pytest.approx(5.0 / math.cos(w.beam_angles[89]), abs=2e-3)
    finally:
        w.close()


def test_laser_range_limit_reads_inf():
    cfg = WorldConfig(name="big", arena=Region(-20.0, 20.0, -20.0, 20.0))
    w = World(cfg, seed=0)
    try:
        w.reset(start=(0.0, 0.0, 0.0), moving_count=0)
        assert np.all(np.isinf(w.scan()))  # every wall is 20 m away, the laser reaches 7
    finally:
        w.close()


# ---- collisions -------------------------------------------------------------------------------


@pytest.mark.parametrize("block", [True, False])
def test_driving_into_a_box_collides(block):
    cfg = _open_world(boxes=(Box(1.0, 0.0, 0.4, 2.0),))
    w = World(cfg, seed=0, block_on_collision=block)
    try:
        w.reset(start=(0.0, 0.0, 0.0), moving_count=0)
        # the box face is at x = 0.8, the robot front at x + 0.2: contact after 0.6 m (12 steps)
        hits = [w.step(0.5, 0.0) for _ in range(15)]
        first = next(k for k, h in enumerate(hits) if h.collided)
        assert first == 11  # x = 0.6 after 12 steps: touching
        x = w.pose[0]
        if block:
            assert all(h.blocked for h in hits[first:])
            assert x == pytest.approx(0.55, abs=1e-9)  # the last free position
            assert w.v == 0.0
        else:
            assert not any(h.blocked for h in hits)
            assert x == pytest.approx(0.75, abs=1e-9)
        assert w.robot_collides() == (not block)
    finally:
        w.close()


def test_occupied_agrees_with_an_exhaustive_bullet_query():
    # the 2D prefilter only skips bodies that cannot be near: compare with asking Bullet
    # about every body, at random points of a randomised world, for the margins in use
    w = World(load_world("train"), seed=4)
    try:
        w.reset(moving_count=4)
        rng = np.random.default_rng(0)
        ids = w._obstacle_ids()
        disagreements, occupied_count = 0, 0
        for _ in range(1000):  # > _GRID_AFTER per margin: the lookup grid answers most of them
            x, y = rng.uniform(-5.0, 5.0, 2)
            margin = float(rng.choice([0.0, 0.3]))
            fast = w.occupied(float(x), float(y), margin)
            w.client.resetBasePositionAndOrientation(w.robot_id, [x, y, 0.25], [0, 0, 0, 1])
            full = any(w.client.getClosestPoints(w.robot_id, o, margin) for o in ids)
            w.client.resetBasePositionAndOrientation(w.robot_id, [w.x, w.y, 0.25], [0, 0, 0, 1])
            disagreements += fast != full
            occupied_count += full
        assert disagreements == 0
        assert 100 < occupied_count < 900  # both answers were exercised
        r = w.cfg.robot.radius
        assert isinstance(w._grids[r + 0.0], tuple) and isinstance(w._grids[r + 0.3], tuple)
    finally:
        w.close()


# ---- determinism and moving obstacles -----------------------------------------------------


def _drive(world_name, seed, steps=150):
    w = World(load_world(world_name), seed=seed)
    try:
        w.reset()
        out = [w.pose]
        for k in range(steps):
            w.step(0.3, 0.5 * math.sin(0.1 * k))
            out.append(w.pose + tuple(w.moving_xy.ravel()) + tuple(w.scan()[::20]))
        return out
    finally:
        w.close()


def test_same_seed_same_episode_other_seed_other_episode():
    a, b, c = _drive("train", 21), _drive("train", 21), _drive("train", 22)
    assert a == b
    assert a[0] != c[0]


def test_reset_with_seed_reproduces_the_episode():
    w = World(load_world("test_map_dynamic"), seed=0)
    try:
        w.reset(seed=9)
        first = (w.pose, w.goal, w.moving_xy.copy())
        w.reset(seed=10)
        w.reset(seed=9)
        assert (w.pose, w.goal) == first[:2] and np.array_equal(w.moving_xy, first[2])
        assert w.cfg.start_region.contains(w.x, w.y)
        assert w.cfg.start_yaw[0] <= w.yaw <= w.cfg.start_yaw[1]
    finally:
        w.close()


def test_moving_obstacles_stay_in_the_arena_below_robot_speed():
    cfg = load_world("test_map_dynamic")
    m, a = cfg.moving, cfg.arena
    w = World(cfg, seed=2)
    try:
        w.reset()
        assert len(w.moving_xy) == m.count
        assert np.all(w.moving_speed < cfg.robot.v_max) and np.all(w.moving_speed <= m.speed_max)
        prev = w.moving_xy.copy()
        moved = 0.0
        for k in range(1500):
            w.step(0.0, 0.0)  # the robot stands still; the obstacles wander around it
            xy = w.moving_xy
            assert np.all(xy[:, 0] >= a.x_min + m.radius) and np.all(xy[:, 0] <= a.x_max - m.radius)
            assert np.all(xy[:, 1] >= a.y_min + m.radius) and np.all(xy[:, 1] <= a.y_max - m.radius)
            step = np.hypot(*(xy - prev).T)
            assert np.all(step <= m.speed_max * cfg.dt + 1e-12)
            moved += float(step.sum())
            prev = xy.copy()
            assert not w.robot_collides() or k == 0  # they yield to the robot
        assert moved > 0.5 * m.speed_min * cfg.dt * 1500 * m.count  # and they do move
    finally:
        w.close()


def test_world_imports_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "from sim_bridge.world import World\nfrom sim_bridge.world_config import load_world\n"
            "w = World(load_world('test_map'), seed=0); w.reset(); print(len(w.scan()))\n"
            "import sim_bridge.render, gr_drl_ros.benchmarks.sim\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "180"


def test_leaving_the_robot_out_of_the_ray_test_changes_no_range():
    # the robot's filter mask keeps Bullet's rays from testing it (they start outside it and
    # point away); with the robot back in the ray test every range must be the same
    w = World(load_world("train"), seed=8)
    try:
        w.reset(moving_count=4)
        rng = np.random.default_rng(1)
        for k in range(40):
            w.step(0.5, float(rng.uniform(-1.0, 1.0)))
            fast = w.scan()
            w.client.setCollisionFilterGroupMask(w.robot_id, -1, 1, -1)
            full = w.scan()
            w.client.setCollisionFilterGroupMask(w.robot_id, -1, 1, 0)
            assert np.array_equal(fast, full)
            assert np.all(fast > w.cfg.robot.radius)
    finally:
        w.close()


def test_lookup_grid_lists_every_body_the_exact_prefilter_finds(monkeypatch):
    import sim_bridge.world as world_mod

    monkeypatch.setattr(world_mod, "_GRID_AFTER", 0)
    w = World(load_world("train"), seed=5)
    try:
        w.reset(moving_count=0)
        rng = np.random.default_rng(2)
        for reach in (0.2, 0.45, 0.5):
            extra = 0
            for _ in range(500):
                x, y = (float(v) for v in rng.uniform(-6.0, 6.0, 2))
                exact = set(w._static_near_exact(x, y, reach))
                listed = set(w._static_near(x, y, reach))
                assert exact <= listed, (x, y, reach)
                extra += len(listed - exact)
            assert isinstance(w._grids[reach], tuple)
            assert extra < 500 * 2  # a superset, but not everything
    finally:
        w.close()


def test_long_dynamic_run_is_the_same_with_and_without_the_lookup_grid(monkeypatch):
    import sim_bridge.world as world_mod

    runs = []
    for after in (0, 10**9):
        monkeypatch.setattr(world_mod, "_GRID_AFTER", after)
        w = World(load_world("test_map_dynamic"), seed=6, block_on_collision=True)
        try:
            w.reset()
            rng = np.random.default_rng(3)
            out = []
            for _ in range(800):
                r = w.step(float(rng.uniform(0.0, 0.5)), float(rng.uniform(-1.0, 1.0)))
                out.append((w.pose, r.collided, w.moving_xy.tobytes(), w.scan().tobytes()))
            runs.append(out)
        finally:
            w.close()
    assert runs[0] == runs[1]
    assert any(c for _, c, _, _ in runs[0])  # it did bump into things


def test_laser_threads_do_not_change_the_ranges():
    from sim_bridge.world import World
    from sim_bridge.world_config import load_world

    cfg = load_world("test_map_dynamic")
    worlds = [World(cfg, seed=4, laser_threads=t) for t in (1, 0)]
    try:
        for w in worlds:
            w.reset(seed=4)
        for k in range(30):
            scans = []
            for w in worlds:
                w.step(0.4, 0.5 * math.sin(0.2 * k))
                scans.append(w.scan())
            np.testing.assert_array_equal(scans[0], scans[1])
    finally:
        for w in worlds:
            w.close()
    with pytest.raises(ValueError, match="laser_threads"):
        World(cfg, laser_threads=-1)
