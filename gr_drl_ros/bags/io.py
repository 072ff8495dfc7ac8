"""Bag I/O: writing and reading rosbag2 bags (``metadata.yaml`` + ``.mcap``) without ROS.

This module owns the on-disk format of the package's recordings. It imports neither rclpy
nor message types: the recorder node hands it the CDR bytes exactly as DDS delivered them
(``raw=True`` subscriptions, i.e. what ``rclpy.serialization.serialize_message`` produces),
and readers get the same bytes back, or messages deserialised by rosbags' typestore.

Writing (:class:`BagWriter`)
    The layout is rosbag2's (Jazzy, metadata version 9): a bag directory holding
    ``metadata.yaml`` and one or more ``<bag>_<i>.mcap`` files (``<i>`` counts splits).
    The MCAP files are written with the ``mcap`` package's writer, ``ros2`` profile, one
    schema per message type holding the ``ros2msg`` definition and the channel metadata
    (``offered_qos_profiles``, ``topic_type_hash``) that rosbags and rosbag2 write; message
    definitions and RIHS01 type hashes come from rosbags' Jazzy typestore (extended from the
    ``share/<pkg>/msg/*.msg`` files of the install for types it lacks).

    Why not rosbags' own ``Writer``: it closes an MCAP chunk only when 1 MiB has piled up
    and writes ``metadata.yaml`` only on close, so a killed recorder could lose minutes of a
    small-topic recording and leave no metadata; it also has no splitting. ``mcap.Writer``
    has a public ``flush()`` that finishes the chunk in progress, so :meth:`BagWriter.flush`
    (called every second by ``record_bag``) puts every message received so far into a
    complete, indexed chunk on disk and rewrites ``metadata.yaml`` atomically. After a
    SIGKILL the file lacks only its summary and footer; :func:`open_bag` reads it up to the
    last complete chunk and :func:`recover_bag` rewrites it as a complete bag that every
    reader opens.

Reading (:func:`open_bag`)
    A tolerant record-level scan of every MCAP file of the bag: a truncated file (killed
    recorder), a damaged chunk (CRC mismatch, bad length), a missing or unparsable
    ``metadata.yaml`` each become a :attr:`Bag.problems` entry naming the file and what is
    wrong, and every message that can be read is still returned. Only a bag from which
    nothing can be read raises (:class:`BagNotFoundError`, :class:`EmptyBagError`,
    :class:`CorruptBagError`); :meth:`Bag.require` raises :class:`MissingTopicsError` naming
    the topics a consumer needs that the bag lacks.

The parts live in :mod:`gr_drl_ros.bags.format` (constants, errors, types, QoS),
:mod:`gr_drl_ros.bags.writer` and :mod:`gr_drl_ros.bags.reader`; this module gathers their public
names (``from gr_drl_ros.bags import io as bag_io`` is how the package uses them) and holds the
``python -m gr_drl_ros.bags.io info|recover`` command.
"""

from __future__ import annotations

import logging
import sys
from typing import Optional, Sequence

from gr_drl_ros.bags.format import (INFINITE, LIBRARY, MCAP_MAGIC, METADATA_VERSION, ROS_DISTRO,  # noqa: F401
                                    STORAGE_ID, BagError, BagNotFoundError, CorruptBagError, EmptyBagError,
                                    MissingTopicsError, Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime, deserialize, make_qos, message_definition,
                                    qos_from_metadata, qos_to_yaml, serialize, typestore)
from gr_drl_ros.bags.reader import (Bag, BagMessage, TopicInfo, check_metadata, normalize_topic,  # noqa: F401
                                    open_bag, recover_bag)
from gr_drl_ros.bags.writer import BagWriter, write_bag  # noqa: F401


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m gr_drl_ros.bags.io info BAG`` | ``recover SRC DST``: inspect or repair a bag.

    ``info`` prints topics, types, counts, duration and every problem found; ``recover``
    rewrites what can be read of a killed or damaged bag as a complete one. Exit code 2 with
    one line when the bag cannot be read.
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m gr_drl_ros.bags.io", description="Inspect or repair a bag.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("info", help="topics, counts, problems").add_argument("bag")
    rec = sub.add_parser("recover", help="rewrite a killed/damaged bag as a complete one")
    rec.add_argument("src")
    rec.add_argument("dst")
    a = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.ERROR)
    try:
        if a.cmd == "info":
            print(open_bag(a.bag).summary())
        else:
            bag = recover_bag(a.src, a.dst)
            print(f"recovered {bag.message_count} messages of {a.src} into {a.dst}"
                  + "".join(f"\n  problem in the source: {p}" for p in bag.problems))
    except (BagError, OSError) as e:  # FileExistsError is an OSError
        print(f"bag_io: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
