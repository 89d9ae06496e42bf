"""The message types of the format: ROS 2 Humble's standard types plus the ``.msg`` files here.

The ``.msg`` files under ``formats/msg/<package>/msg/`` are the definitions of gazelog's own
types (``gazelog_msgs``) and of the Foxglove overlay types gazelog writes (``foxglove_msgs``).
They are registered into a rosbags typestore, which gives the ``ros2msg`` schema text stored in
every MCAP file and the reference serializer the hand-packed codecs are tested against.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: Schema encoding and message encoding of every channel (MCAP ``ros2`` profile).
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"


def msg_files() -> dict[str, str]:
    """Every shipped ``.msg`` definition, by its ROS 2 type name (``pkg/msg/Name``)."""
    out: dict[str, str] = {}
    root = resources.files("gazelog.formats") / "msg"
    for pkg in sorted(root.iterdir(), key=lambda p: p.name):
        if not pkg.is_dir():
            continue
        for item in sorted((pkg / "msg").iterdir(), key=lambda p: p.name):
            if item.name.endswith(".msg"):
                out[f"{pkg.name}/msg/{item.name[:-4]}"] = item.read_text(encoding="utf-8")
    return out


@cache
def typestore() -> Any:
    """A rosbags typestore with ROS 2 Humble's types and gazelog's ``.msg`` types."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in msg_files().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


@cache
def schema_text(msg_type: str) -> bytes:
    """The ``ros2msg`` schema data for an MCAP Schema record: the definition and its dependencies."""
    text, _ = typestore().generate_msgdef(msg_type, ros_version=2)
    return str(text).encode("utf-8")
