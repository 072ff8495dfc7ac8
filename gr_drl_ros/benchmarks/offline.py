"""``benchmark offline``: throughput of offline recognition over a recorded bag.

    benchmark offline [--bag bags/static_G3] [--model PATH] [--measure likelihood]
                      [--observations 100000] [--rounds 3] [--threads 1] [--precision bfloat16]
                      [--per-message] [--json]

Four figures, each the best of ``--rounds`` (the machine is shared and noisy), for the measure
named (the default is the recogniser's default measure; issue 12's 50,000 observations/s is
stated for ``likelihood``):

- ``read``: opening the bag and decoding odometry, scans and commands into paired arrays
  (:func:`gr_drl_ros.evaluation.bag.read_bag_data`), in observations/s and messages/s;
- ``recognise``: :func:`gr_drl_ros.evaluation.bag.evaluate_data` (the node's bookkeeping, one
  batched critic pass per goal set, cumulative posteriors) over the bag's observations
  repeated end to end up to ``--observations`` (time shifted so every repeat is a fresh
  stretch of the same run), in observations/s. Target: >= 50,000 observations/s;
- ``end_to_end``: ``evaluate bag`` on the bag as a user runs it (read + recognise), obs/s;
  one small bag is mostly opening it;
- ``large_bag``: the whole path from bag to posteriors on a long recording: the bag's messages,
  every topic, repeated into a bag of about ``--observations`` observations (stamps and receive
  times shifted so that every repeat is a fresh stretch), written once to a temporary directory,
  then read, decoded, paired and recognised (:func:`read_bag_data` + :func:`evaluate_data`),
  in observations/s. Target: >= 50,000 observations/s.

``--precision bfloat16`` runs the networks' hidden layers in bfloat16, as ``evaluate bag
--precision bfloat16`` does (:func:`gr_drl_ros.core.measures.score_states`).
``--per-message`` feeds every message through the node's ``Bookkeeper`` one by one (the path a
bag whose commands wait for their scans takes, see :mod:`gr_drl_ros.evaluation.bag_feed`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import struct
import tempfile
import time
from pathlib import Path

import numpy as np

from gr_drl_ros.evaluation import bag as bag_eval

from gr_drl_ros.bags import io as bag_io

from gr_drl_ros import paths
from gr_drl_ros.paths import SOURCE_ROOT

DEFAULT_BAG = SOURCE_ROOT / "bags" / "static_G3"


def tile(data: bag_eval.BagData, n_obs: int) -> bag_eval.BagData:
    """``data``'s odometry, scans and commands repeated until about ``n_obs`` commands, each
    repeat shifted in time (stamps and receive times), one goal set at the start."""
    n_cmd = max(1, len(data.cmds))
    reps = max(1, int(np.ceil(n_obs / n_cmd)))
    keep = data.kinds != bag_eval.KIND_GOALS
    kinds, index = data.kinds[keep], data.index[keep]
    span_ns = int(max(data.odom_ns.max(), data.scan_ns.max()) - min(data.odom_ns.min(), data.scan_ns.min())) \
        + 100_000_000
    recv_span = int(data.cmd_recv.max() - data.cmd_recv.min()) + 100_000_000
    sizes = {bag_eval.KIND_ODOM: len(data.odom_ns), bag_eval.KIND_SCAN: len(data.scan_ns),
             bag_eval.KIND_CMD: len(data.cmds)}
    per_rep = np.array([sizes[int(k)] for k in kinds.tolist()], dtype=np.int64)
    return dataclasses.replace(
        data,
        kinds=np.tile(kinds, reps),
        index=np.concatenate([index + r * per_rep for r in range(reps)]),
        odom_ns=np.concatenate([data.odom_ns + r * span_ns for r in range(reps)]),
        odom_poses=np.tile(data.odom_poses, (reps, 1)),
        scan_ns=np.concatenate([data.scan_ns + r * span_ns for r in range(reps)]),
        scans=np.tile(data.scans, (reps, 1)) if isinstance(data.scans, np.ndarray) else list(data.scans) * reps,
        cmds=np.tile(data.cmds, (reps, 1)),
        cmd_ns=None if data.cmd_ns is None else np.concatenate([data.cmd_ns + r * span_ns for r in range(reps)]),
        cmd_recv=np.concatenate([data.cmd_recv + r * recv_span for r in range(reps)]),
        goal_sets=[],
        estimates=[],
        odom_ok=None if data.odom_ok is None else np.tile(data.odom_ok, reps),
        scan_ok=None if data.scan_ok is None else np.tile(data.scan_ok, reps))


#: types whose CDR starts with a builtin_interfaces/Time (a Header's stamp, or Clock's clock)
STAMPED_FIRST = ("nav_msgs/msg/Odometry", "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/JointState",
                 "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped", "rosgraph_msgs/msg/Clock")


def write_tiled_bag(src: str | Path, dst: Path, n_obs: int) -> int:
    """Write ``src``'s messages repeated until about ``n_obs`` commands to a new bag ``dst``;
    each repeat shifted by whole seconds past the last (receive and send times, and the stamps
    of :data:`STAMPED_FIRST`, little-endian as recorded). Returns the number of messages."""
    from gr_drl_ros.bags.writer import BagWriter

    bag = bag_io.open_bag(src)
    msgs = list(bag.messages())
    n_cmd = max(1, sum(m.topic.endswith("/cmd_vel") for m in msgs))
    reps = max(1, int(np.ceil(n_obs / n_cmd)))
    span_s = int(np.ceil((bag.end_time - bag.start_time) / 1e9)) + 1
    stamp_max = max(int.from_bytes(m.data[4:8], "little", signed=True) for m in msgs
                    if m.msgtype in STAMPED_FIRST and len(m.data) >= 8)
    stamp_span_s = stamp_max - min(int.from_bytes(m.data[4:8], "little", signed=True) for m in msgs
                                   if m.msgtype in STAMPED_FIRST and len(m.data) >= 8) + 1
    shift_s = max(span_s, stamp_span_s)
    with BagWriter(dst) as w:
        for t in bag.topics.values():
            if t.count:
                w.add_topic(t.name, t.msgtype, t.qos)
        for r in range(reps):
            dt = r * shift_s
            for m in msgs:
                data = m.data
                if dt and m.msgtype in STAMPED_FIRST and len(data) >= 8 and data[1] == 0x01:
                    sec = struct.unpack_from("<i", data, 4)[0] + dt
                    data = data[:4] + struct.pack("<i", sec) + data[8:]
                w.write(m.topic, m.timestamp + dt * 1_000_000_000, data, m.publish_time + dt * 1_000_000_000)
    return reps * len(msgs)


def _timings(a, policy, cfg, data, goals, ids) -> tuple:
    """Best of ``a.rounds`` of each figure (seconds) and the observation counts."""
    bulk = not a.per_message
    best_read = best_rec = best_e2e = best_large = best_large_read = float("inf")
    big = tile(data, a.observations)
    n_big = n_large = 0

    def evaluate(d):
        return bag_eval.evaluate_data(d, policy, cfg, world_goals=goals, world_ids=ids, bulk=bulk,
                                      precision=a.precision)

    with tempfile.TemporaryDirectory(prefix="gr_offline_") as tmp:
        large = Path(tmp) / "large"
        n_large_msgs = write_tiled_bag(a.bag, large, a.observations)
        for _ in range(max(1, a.rounds)):
            t0 = time.perf_counter()
            d = bag_eval.read_bag_data(a.bag)
            best_read = min(best_read, time.perf_counter() - t0)
            t0 = time.perf_counter()
            evaluate(d)
            best_e2e = min(best_e2e, best_read + time.perf_counter() - t0)
            t0 = time.perf_counter()
            n_big = len(evaluate(big).t)
            best_rec = min(best_rec, time.perf_counter() - t0)
            t0 = time.perf_counter()
            d = bag_eval.read_bag_data(large)
            t1 = time.perf_counter()
            n_large = len(evaluate(d).t)
            t2 = time.perf_counter()
            if t2 - t0 < best_large:
                best_large, best_large_read = t2 - t0, t1 - t0
    return best_read, best_e2e, best_rec, n_big, best_large, best_large_read, n_large, n_large_msgs


def main(argv=None) -> int:
    from gr_drl_ros.core.measures import PRECISIONS
    from gr_drl_ros.core.recognizer import MEASURES, RecognizerConfig
    from gr_drl_ros.core.td3 import ModelLoadError, load_policy

    ap = argparse.ArgumentParser(prog="benchmark offline", description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", default=str(DEFAULT_BAG))
    ap.add_argument("--model", default=None, help="TD3 checkpoint (default: the shipped model)")
    ap.add_argument("--measure", default=RecognizerConfig().measure, choices=MEASURES)
    ap.add_argument("--observations", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (default 1, as evaluate bag and recognizer_node)")
    ap.add_argument("--precision", choices=PRECISIONS, default="float32",
                    help="the networks' hidden layers in float32 (default, the node's) or bfloat16 "
                         "(evaluate bag --precision)")
    ap.add_argument("--per-message", action="store_true",
                    help="feed every message through the Bookkeeper one by one (no bulk path)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.threads < 1:
        ap.error(f"--threads must be >= 1, got {a.threads}")
    import torch

    torch.set_num_threads(a.threads)
    try:
        policy = load_policy(a.model or paths.default_model())
        data = bag_eval.read_bag_data(a.bag)
    except (ModelLoadError, bag_io.BagError, ValueError) as e:
        print(f"benchmark offline: {e}")
        return 2
    cfg = RecognizerConfig(measure=a.measure)
    goals, ids = bag_eval.node_goals(None, data)
    n_msgs = bag_io.open_bag(a.bag).message_count

    best_read, best_e2e, best_rec, n_big, best_large, best_large_read, n_large, n_large_msgs = \
        _timings(a, policy, cfg, data, goals, ids)
    n = len(data.cmds)
    results = [
        {"benchmark": "offline_read", "bag": Path(a.bag).name, "observations": n, "messages": n_msgs,
         "obs_per_s": round(n / best_read), "msgs_per_s": round(n_msgs / best_read)},
        {"benchmark": "offline_recognise", "measure": a.measure, "precision": a.precision, "goals": len(ids), "observations": n_big,
         "obs_per_s": round(n_big / best_rec), "target_obs_per_s": 50_000},
        {"benchmark": "offline_end_to_end", "bag": Path(a.bag).name, "observations": n,
         "obs_per_s": round(n / best_e2e)},
        {"benchmark": "offline_large_bag", "bag": f"{Path(a.bag).name} x {n_large_msgs // max(1, n_msgs)}",
         "measure": a.measure, "precision": a.precision, "messages": n_large_msgs, "observations": n_large,
         "obs_per_s": round(n_large / best_large), "read_share": round(best_large_read / best_large, 3),
         "target_obs_per_s": 50_000, "per_message": a.per_message},
    ]
    if a.json:
        for r in results:
            print(json.dumps(r))
    else:
        r0, r1, r2, r3 = results
        print(f"offline read ({r0['bag']}: {n_msgs} messages, {n} observations): "
              f"{r0['msgs_per_s']:,} messages/s = {r0['obs_per_s']:,} observations/s")
        print(f"offline recognise ({a.measure}, {a.precision}, {len(ids)} goals, {n_big:,} observations): "
              f"{r1['obs_per_s']:,} observations/s (target >= 50,000)")
        print(f"offline end to end (read + recognise {r2['bag']}): {r2['obs_per_s']:,} observations/s")
        print(f"offline large bag ({a.measure}, {a.precision}, {r3['bag']}: {n_large_msgs:,} messages, {n_large:,} observations; "
              f"bag to posteriors): {r3['obs_per_s']:,} observations/s, {100 * r3['read_share']:.0f} % reading "
              f"(target >= 50,000){' [per message]' if a.per_message else ''}")
    return 0
