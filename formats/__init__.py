"""The gazelog dataset format, version 1: its spec (``SPEC.md``), schema, writer, reader and validator.

Public surface::

    from gazelog.formats import DatasetWriter, DatasetReader, StreamKind, validate_dataset
"""

from __future__ import annotations

from gazelog.formats.kinds import KINDS, StreamKind, kind_spec
from gazelog.formats.manifest import FORMAT_VERSION, SessionInfo, StreamInfo
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.formats.reader import DatasetReader, Message, VideoImage
from gazelog.formats.validate import ValidationReport, validate_dataset
from gazelog.formats.writer import DatasetWriter, SessionWriter

__all__ = [
    "FORMAT_VERSION",
    "KINDS",
    "CameraIntrinsics",
    "DatasetReader",
    "DatasetWriter",
    "Message",
    "SessionInfo",
    "SessionWriter",
    "StreamInfo",
    "StreamKind",
    "ValidationReport",
    "VideoImage",
    "kind_spec",
    "validate_dataset",
]
