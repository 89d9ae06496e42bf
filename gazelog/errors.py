"""The gazelog exception tree.

Every failure that gazelog can diagnose raises a subclass of :class:`GazelogError`. Each
subclass is one kind of failure and carries the facts as attributes (the file, the field,
what was found, what was expected), so callers can react without parsing messages, and the
CLI can print ``error: <message>`` and choose an exit code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class GazelogError(Exception):
    """Root of every error gazelog raises on purpose."""

    exit_code: int = 2

    def __init__(self, message: str, *, path: str | Path | None = None) -> None:
        self.path = None if path is None else Path(path)
        self.message = message
        super().__init__(self._compose())

    def _compose(self) -> str:
        return self.message if self.path is None else f"{self.path}: {self.message}"


class NotADatasetError(GazelogError):
    """The folder is not a gazelog dataset (no readable ``gazelog.json``)."""


class UnsupportedVersionError(GazelogError):
    """The dataset was written in a format version this gazelog cannot read."""

    def __init__(self, path: str | Path, *, found: str, supported: str, action: str = "read") -> None:
        self.found = found
        self.supported = supported
        self.action = action
        what = f"major version {supported}" if action == "read" else f"version {supported}"
        super().__init__(
            f"format version {found} is newer than this gazelog supports "
            f"(expected {what}); upgrade gazelog to {action} it",
            path=path,
        )


class ManifestError(GazelogError):
    """The manifest does not conform to its JSON Schema or is inconsistent."""

    def __init__(self, path: str | Path, *, pointer: str, found: Any, expected: str) -> None:
        self.pointer = pointer
        self.found = found
        self.expected = expected
        super().__init__(f"at {pointer or '/'}: found {found!r}, expected {expected}", path=path)


class MissingFileError(GazelogError):
    """A file the manifest lists, or a file an operation needs, does not exist."""


class CorruptFileError(GazelogError):
    """A data file exists but cannot be decoded (truncated, bad CRC, wrong magic, ...)."""

    def __init__(self, path: str | Path, *, detail: str) -> None:
        self.detail = detail
        super().__init__(f"corrupt or truncated file: {detail}", path=path)


class InvalidDataError(GazelogError):
    """Input arrays handed to the writer (or another API) break a rule of the format."""

    def __init__(self, where: str, *, found: Any, expected: str) -> None:
        self.where = where
        self.found = found
        self.expected = expected
        super().__init__(f"{where}: found {found}, expected {expected}")


class SessionExistsError(GazelogError):
    """A session with that id is already in the dataset and overwriting was not asked for."""

    exit_code = 3


class InterruptedWriteError(GazelogError):
    """A crash interrupted a commit; ``gazelog recover DATASET`` (or opening a writer) repairs it."""


class NotFoundError(GazelogError, LookupError):
    """A session, stream, topic or column that was asked for does not exist."""

    def __init__(self, what: str, name: str, *, available: list[str] | tuple[str, ...]) -> None:
        self.what = what
        self.name = name
        self.available = tuple(available)
        shown = ", ".join(self.available) if self.available else "none"
        super().__init__(f"no {what} {name!r}; available: {shown}")


class UsageError(GazelogError):
    """A command or function was called with arguments that do not fit together."""


class SourceFormatError(GazelogError):
    """A source recording (Pupil, Motive, VR log, ROS bag) breaks its format at one place.

    ``location`` names the line (``line 12``), the record (``record 7``) or the field
    (``column 'Time'``) where the problem is.
    """

    def __init__(self, path: str | Path, *, location: str, found: Any, expected: str) -> None:
        self.location = location
        self.found = found
        self.expected = expected
        super().__init__(f"{location}: found {found}, expected {expected}", path=path)


class UnsupportedFormatError(GazelogError):
    """A source file is recognised but in a format (or version) gazelog does not convert."""

    def __init__(self, path: str | Path, *, found: str, supported: str) -> None:
        self.found = found
        self.supported = supported
        super().__init__(f"unsupported format: {found}; gazelog converts {supported}", path=path)


class SyncError(GazelogError):
    """Clocks could not be synchronised (no overlap, no usable signal, inconsistent anchors)."""


class ConversionError(GazelogError):
    """A session of a study could not be converted (the worker's error, kept as text)."""

    def __init__(self, study_file: str | Path, *, session: str, detail: str) -> None:
        self.session = session
        self.detail = detail
        super().__init__(f"session {session!r} failed to convert: {detail}", path=study_file)


class ConflictError(GazelogError):
    """A write to an annotation layer names a revision that is not the layer's current one
    (another tab or process wrote first), or there is nothing to undo or redo.

    ``expected`` is the revision the write was made against, ``found`` the layer's revision.
    """

    exit_code = 3

    def __init__(self, what: str, *, expected: int, found: int, detail: str | None = None) -> None:
        self.what = what
        self.expected = expected
        self.found = found
        why = detail or f"made against revision {expected}, but it is at revision {found}"
        super().__init__(f"{what}: {why}")
