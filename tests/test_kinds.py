"""The ``.msg`` files in formats/msg are the kinds' records, field for field."""

from __future__ import annotations

import re

import pytest

from gazelog.formats.kinds import KINDS, ColumnType, StreamKind, unit_of
from gazelog.formats.typestore import msg_files, schema_text

ROS_TYPES = {ColumnType.INT64: "int64", ColumnType.FLOAT64: "float64", ColumnType.STRING: "string"}
CUSTOM = [k for k, spec in KINDS.items() if spec.is_custom_msg]


def _fields(text: str) -> list[tuple[str, str]]:
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if line and "=" not in line:
            typ, name = line.split()
            out.append((typ, name))
    return out


@pytest.mark.parametrize("kind", CUSTOM, ids=lambda k: k.value)
def test_custom_msg_file_is_header_device_time_and_the_record_columns(kind: StreamKind) -> None:
    spec = KINDS[kind]
    text = msg_files()[spec.msg_type]
    expected = [("std_msgs/Header", "header"), ("int64", "t_device_ns")]
    expected += [(ROS_TYPES[c.type], c.name) for c in spec.columns]
    assert _fields(text) == expected
    # Units noted in the .msg comments agree with the column names.
    for line in text.splitlines():
        m = re.match(r"^\w+ (\w+)\s+# \[(.+)\]$", line)
        if m:
            assert unit_of(m.group(1)) == m.group(2)


def test_every_kind_has_a_schema_with_its_definition_first() -> None:
    for spec in KINDS.values():
        text = schema_text(spec.msg_type).decode()
        assert text.strip()
        if spec.is_custom_msg:
            first = text.split("=" * 80)[0]
            assert _fields(first)[0] == ("std_msgs/Header", "header")
            assert "MSG: std_msgs/Header" in text


def test_standard_kinds_map_onto_standard_types() -> None:
    assert KINDS[StreamKind.POSE].msg_type == "geometry_msgs/msg/PoseStamped"
    assert KINDS[StreamKind.JOINT_STATE].msg_type == "sensor_msgs/msg/JointState"
    assert {c.name for c in KINDS[StreamKind.POSE].columns} == {"x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"}
