"""The rosbag2 (Jazzy, metadata v9) and MCAP layout the package's bags follow: constants, the
errors raised for bags that cannot serve what was asked, message types and definitions
(rosbags' typestore), CDR (de)serialisation and QoS profiles. Pure: no rclpy, no message types.
"""

from __future__ import annotations

import logging
import os
import re
import sys
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Sequence

import yaml
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

if TYPE_CHECKING:
    from gr_drl_ros.bags.reader import Bag

log = logging.getLogger(__name__)

METADATA_VERSION = 9  #: rosbag2 Jazzy's metadata.yaml version
ROS_DISTRO = "jazzy"
STORAGE_ID = "mcap"
MCAP_MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "gr_drl_ros"  # the writer named in each MCAP header

#: MCAP record opcodes (the reader scans records itself to survive damaged files)
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX = 0x07
OP_DATA_END = 0x0F


# --------------------------------------------------------------------------------------------
# Errors


class BagError(Exception):
    """Base of the errors raised for bags that cannot serve what was asked."""


class BagNotFoundError(BagError):
    """The path is neither a bag directory nor an ``.mcap`` file."""


class EmptyBagError(BagError):
    """The bag holds no message at all."""


class CorruptBagError(BagError):
    """No message could be read from the bag's files (bad magic, not MCAP, damaged data)."""


class MissingTopicsError(BagError):
    """The bag lacks topics a consumer needs. ``bag`` still holds what could be read."""

    def __init__(self, message: str, missing: Sequence[str], bag: "Bag"):
        super().__init__(message)
        self.missing = list(missing)
        self.bag = bag


# --------------------------------------------------------------------------------------------
# Message types, definitions and QoS (pure)


@lru_cache(maxsize=1)
def typestore():
    """rosbags' Jazzy typestore (common_interfaces), shared by writers and readers."""
    return get_typestore(Stores.ROS2_JAZZY)


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    return dirs


def _register_from_share(msgtype: str, depth: int = 0) -> None:
    """Register ``pkg/msg/Name`` (and what it uses) from the install's ``.msg`` files."""
    store = typestore()
    if msgtype in store.fielddefs or depth > 20:
        return
    pkg, _, name = msgtype.split("/")
    for d in _share_dirs():
        f = d / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            types = get_types_from_msg(f.read_text(), msgtype)
            store.register(types)
            return
    raise KeyError(f"message type '{msgtype}' is not in rosbags' Jazzy typestore and no "
                   f"{pkg}/msg/{name}.msg was found under {', '.join(map(str, _share_dirs()))}")


def message_definition(msgtype: str) -> tuple[str, str]:
    """The ``ros2msg`` definition text and RIHS01 hash of a type, as rosbag2 stores them.

    Args:
        msgtype: a full type name, ``sensor_msgs/msg/LaserScan``.

    Raises:
        KeyError: the type is unknown to the typestore and to the install.
    """
    store = typestore()
    for _ in range(30):
        try:
            msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
            return msgdef, store.hash_rihs01(msgtype)
        except Exception as e:  # an unknown (sub)type: load it from the install, then retry
            missing = _missing_type(e, msgtype)
            if missing is None:
                raise
            _register_from_share(missing)
    raise KeyError(f"could not resolve the definition of '{msgtype}'")


def _missing_type(err: Exception, msgtype: str) -> Optional[str]:
    store = typestore()
    if msgtype not in store.fielddefs:
        return msgtype
    m = re.search(r"([A-Za-z0-9_]+/msg/[A-Za-z0-9_]+)", str(err))
    if m and m.group(1) not in store.fielddefs:
        return m.group(1)
    return None


def deserialize(data: bytes, msgtype: str) -> Any:
    """Deserialise CDR bytes into a rosbags message object (attributes as in rclpy)."""
    try:
        return typestore().deserialize_cdr(data, msgtype)
    except KeyError:
        message_definition(msgtype)  # registers it from the install
        return typestore().deserialize_cdr(data, msgtype)


def serialize(msg: Any, msgtype: str) -> bytes:
    """Serialise a rosbags message object to CDR bytes (the same bytes rclpy produces)."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


INFINITE = QosTime(9223372036, 854775807)  #: an infinite QoS duration, as rosbag2 Jazzy writes it


def make_qos(reliability: str = "reliable", durability: str = "volatile", depth: int = 10,
             history: str = "keep_last") -> Qos:
    """A rosbags :class:`Qos` from policy names (``best_effort``, ``transient_local``...)."""
    return Qos(QosHistory[history.upper()], int(depth), QosReliability[reliability.upper()],
               QosDurability[durability.upper()], INFINITE, INFINITE, QosLiveliness.AUTOMATIC,
               INFINITE, False)


def qos_to_yaml(profiles: Sequence[Qos]) -> str:
    """The ``offered_qos_profiles`` string of MCAP channel metadata (version 9 layout)."""
    if not profiles:
        return ""
    return yaml.safe_dump(dump_qos_v9(list(profiles)), default_flow_style=False, sort_keys=False).strip()


YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def qos_from_metadata(value: Any) -> list[Qos]:
    """Parse ``offered_qos_profiles`` as found in metadata.yaml (v8 string or v9 list)."""
    try:
        if isinstance(value, str):
            value = yaml.load(value, Loader=YAML_LOADER)
        return parse_qos(value) if value else []
    except Exception as e:  # malformed QoS must not hide the messages
        log.warning("unparsable offered_qos_profiles %r: %s", value, e)
        return []
