"""A bag through the bookkeeping on whole arrays (gr_drl_ros/evaluation/bag_feed.py,
core.bookkeeping.bulk_observations) gives what the message-by-message Bookkeeper gives: the same
observations, runs, goal sets and skips, on random streams with every rule in play."""

from __future__ import annotations

import numpy as np
import pytest

from gr_drl_ros.core.bookkeeping import NS_PER_S
from gr_drl_ros.core.recognizer import RecognizerConfig
from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.evaluation import bag_feed
from gr_drl_ros.evaluation.bag_data import KIND_CMD, KIND_GOALS, KIND_ODOM, KIND_SCAN, BagData

SPEC = StateSpec()
GOALS = np.array([[1.0, 2.0], [3.0, -1.0], [0.5, 0.5]])


def _stream(seed: int, n_steps: int = 300, wait: bool = False) -> BagData:
    """A recording as a simulator's recorder writes it (odometry, scan of the same stamp, then
    the command), with every irregularity the rules handle: duplicate commands, stamps a little
    or far back, non-finite commands and fields, commands before any odometry, goal sets (the
    same, another, a refused one); ``wait``: one scan whose stamp is not its odometry's."""
    rng = np.random.default_rng(seed)
    kinds, index = [], []
    odom_ns, poses, scan_ns, scans, cmds, goal_sets = [], [], [], [], [], []
    odom_ok, scan_ok = [], []

    def ev(kind, n):
        kinds.append(kind)
        index.append(n)

    def cmd():
        c = rng.uniform([-0.2, -2.5], [0.9, 2.5])  # beyond the limits both ways: the clamp matters
        if rng.random() < 0.03:
            c[rng.integers(2)] = rng.choice([np.nan, np.inf])
        ev(KIND_CMD, len(cmds))
        cmds.append(c)

    for _ in range(int(rng.integers(0, 3))):  # commands before any odometry
        cmd()
    t = 10 * NS_PER_S
    for step in range(n_steps):
        u = rng.random()
        if u < 0.04:
            t -= int(rng.integers(1, 300)) * 1_000_000  # a little back: out of order
        elif u < 0.06:
            t -= int(rng.integers(2, 8)) * NS_PER_S  # far back: time restarts
        elif u < 0.08:
            pass  # the same stamp again: a duplicate
        else:
            t += 100_000_000
        ev(KIND_ODOM, len(odom_ns))
        odom_ns.append(t)
        poses.append(rng.uniform(-5, 5, 3))
        odom_ok.append(rng.random() > 0.02)  # a bad odometry field comes with a bad scan field:
        # one alone leaves the latest odometry and scan of different stamps, a command that waits
        ev(KIND_SCAN, len(scan_ns))
        scan_ns.append(t + (1 if wait and step == n_steps // 2 else 0))
        scans.append(rng.uniform(0.1, 7.0, SPEC.beams))
        scan_ok.append(odom_ok[-1])
        for _ in range(int(rng.choice([1, 1, 1, 2]))):
            cmd()
        if rng.random() < 0.03:
            g = rng.choice(["same", "other", "refused"])
            gs = GOALS if g == "same" else GOALS[:2] + rng.uniform(-1, 1, (2, 2)) if g == "other" \
                else np.array([[np.nan, 0.0]])
            ev(KIND_GOALS, len(goal_sets))
            goal_sets.append((t, gs))
    i64 = (lambda x: np.asarray(x, dtype=np.int64))
    return BagData("stream", np.asarray(kinds, np.int8), i64(index), i64(odom_ns), np.asarray(poses),
                   i64(scan_ns), np.asarray(scans), np.asarray(cmds).reshape(-1, 2), None,
                   np.arange(len(cmds), dtype=np.int64), goal_sets, None, "", [], [],
                   np.asarray(odom_ok), np.asarray(scan_ok))


def _fed_equal(a: bag_feed.Fed, b: bag_feed.Fed) -> None:
    for name in ("stamps", "poses", "ranges", "prevs", "cmds", "runs", "sets", "delivered"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.skipped == b.skipped
    assert list(a.skipped) == list(b.skipped)  # the kinds in the order they first occurred


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("start_goals", [True, False])
def test_bulk_feed_equals_bookkeeper(seed, start_goals):
    data = _stream(seed)
    cfg = RecognizerConfig(measure="likelihood")
    goals, ids = (GOALS, ["A", "B", "C"]) if start_goals else (None, None)
    if not start_goals and not data.goal_sets:
        with pytest.raises(ValueError, match="no candidate_goals"):
            bag_feed.feed(data, SPEC, cfg, None, goals, ids)
        return
    assert bag_feed._bulk(data, SPEC, cfg, goals, ids) is not None  # these take the bulk path
    bulk, sets_bulk = bag_feed.feed(data, SPEC, cfg, None, goals, ids)
    slow, sets_slow = bag_feed.feed(data, SPEC, cfg, None, goals, ids, bulk=False)
    _fed_equal(bulk, slow)
    assert [i for _, i in sets_bulk] == [i for _, i in sets_slow]
    assert len(bulk.stamps) > 50
    kinds = set(slow.skipped)
    if start_goals:  # every rule was exercised somewhere over the seeds; here at least these
        assert {"duplicate", "order"} <= kinds


def test_rules_covered_over_the_seeds():
    """The random streams exercise every skip and restart the bulk path computes."""
    cfg = RecognizerConfig(measure="likelihood")
    kinds, restarted = set(), False
    for seed in range(12):
        fed, _ = bag_feed.feed(_stream(seed), SPEC, cfg, None, GOALS, ["A", "B", "C"], bulk=False)
        kinds |= set(fed.skipped)
        restarted |= len(np.unique(fed.runs)) > len(np.unique(fed.sets))
    assert {"cmd", "waiting", "duplicate", "order", "field", "goals"} <= kinds
    assert restarted  # time going back restarted a run within one goal set


def test_waiting_command_takes_the_bookkeeper():
    """A command whose scan is not its odometry's stamp waits in the Bookkeeper: the bulk path
    declines, and feed() gives the message-by-message result."""
    data = _stream(3, wait=True)
    cfg = RecognizerConfig(measure="likelihood")
    assert bag_feed._bulk(data, SPEC, cfg, GOALS, None) is None
    fed, _ = bag_feed.feed(data, SPEC, cfg, None, GOALS, None)
    slow, _ = bag_feed.feed(data, SPEC, cfg, None, GOALS, None, bulk=False)
    _fed_equal(fed, slow)


def test_tiled_bag_bulk_equals_per_message_and_estimates_match(tmp_path):
    """A recorded bag repeated (``benchmark offline``'s large bag, 3 repeats here): the bulk path
    and the per-message path give the same posteriors, and the recorded estimates are matched
    by the sorted search exactly as by the ordered scan."""
    from gr_drl_ros import paths
    from gr_drl_ros.benchmarks.offline import DEFAULT_BAG, write_tiled_bag
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation import bag as bag_eval

    n_msgs = write_tiled_bag(DEFAULT_BAG, tmp_path / "big", 3 * 208)
    assert n_msgs == 3 * bag_io_count(DEFAULT_BAG)
    data = bag_eval.read_bag_data(tmp_path / "big")
    policy = load_policy(paths.default_model())
    cfg = RecognizerConfig(measure="likelihood")
    goals, ids = bag_eval.node_goals(None, data)
    fast = bag_eval.evaluate_data(data, policy, cfg, world_goals=goals, world_ids=ids)
    slow = bag_eval.evaluate_data(data, policy, cfg, world_goals=goals, world_ids=ids, bulk=False)
    np.testing.assert_array_equal(np.array(fast.posteriors), np.array(slow.posteriors))
    assert len(np.unique(fast.segment)) == 1  # shifted repeats: one run, no restart
    rows = np.flatnonzero(fast.delivered)
    ordered = bag_eval._match_in_order(fast, data.estimates, rows, 1e-6)
    assert bag_eval._match_in_one_pass(fast, data.estimates, rows, 1e-6) == ordered
    assert ordered[1] == fast.n_matched == 3 * 205


def bag_io_count(path) -> int:
    from gr_drl_ros.bags import io as bag_io

    return bag_io.open_bag(path).message_count
