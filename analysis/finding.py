"""A paper's finding checked on our numbers: its statement, whether it holds, and the evidence."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Finding:
    key: str
    statement: str
    #: True or False as our numbers decide it; None when the data cannot tell (too few trials).
    holds: bool | None
    detail: str

    def undecided(self, why: str) -> Finding:
        """The same finding left undecided, with ``why`` added to its evidence."""
        return Finding(self.key, self.statement, None, self.detail + why)
