"""The bounded history a scene graph keeps of its lifelong updates (format version 3, ``docs/lifelong.md``).

Two lists, both bounded so a graph that lives in a home for months does not grow without end:

* ``changes``: one :class:`Change` per anchor a search changed (confirm, move, add, lose_belief) with
  the anchor's belief and centroid before and after;
* ``evidence``: the searches applied (content-hash id, time, source). ``update_graph`` looks an
  evidence id up here, so applying the same search twice changes nothing (idempotence).

Bounding never deletes silently: when a list exceeds its bound the oldest entries go and
``dropped_changes`` / ``dropped_evidence`` count them, so a reader knows the log is truncated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

ChangeKind = Literal["confirm", "move", "add", "lose_belief"]


@dataclass(frozen=True)
class Change:
    """What one search changed on one anchor: belief and centroid before (None for an add) and after."""

    time: float
    evidence: str
    anchor: int
    kind: ChangeKind
    old_belief: float | None
    old_centroid: tuple[float, float, float] | None
    new_belief: float
    new_centroid: tuple[float, float, float]

    def to_dict(self) -> dict[str, Any]:
        old = (
            None
            if self.old_belief is None
            else {"belief": self.old_belief, "centroid": list(self.old_centroid)}
        )
        return {
            "time": self.time,
            "evidence": self.evidence,
            "anchor": self.anchor,
            "kind": self.kind,
            "old": old,
            "new": {"belief": self.new_belief, "centroid": list(self.new_centroid)},
        }

    @classmethod
    def from_model(cls, m) -> Change:
        return cls(
            time=m.time,
            evidence=m.evidence,
            anchor=m.anchor,
            kind=m.kind,
            old_belief=None if m.old is None else m.old.belief,
            old_centroid=None if m.old is None else tuple(m.old.centroid),
            new_belief=m.new.belief,
            new_centroid=tuple(m.new.centroid),
        )


def centroid_tuple(c: np.ndarray) -> tuple[float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]))


@dataclass(frozen=True)
class AppliedSearch:
    """A search whose evidence has been applied to the graph."""

    id: str
    time: float
    source: str


@dataclass
class History:
    """The change log and the applied searches, each bounded (oldest dropped and counted)."""

    changes: list[Change] = field(default_factory=list)
    dropped_changes: int = 0
    evidence: list[AppliedSearch] = field(default_factory=list)
    dropped_evidence: int = 0

    def applied(self, evidence_id: str) -> bool:
        return any(e.id == evidence_id for e in self.evidence)

    def record(
        self, search: AppliedSearch, changes: list[Change], max_changes: int, max_evidence: int
    ) -> None:
        """Append one search and its changes, then drop the oldest beyond the bounds (counted)."""
        self.evidence.append(search)
        self.changes.extend(changes)
        if len(self.changes) > max_changes:
            extra = len(self.changes) - max_changes
            self.changes = self.changes[extra:]
            self.dropped_changes += extra
        if len(self.evidence) > max_evidence:
            extra = len(self.evidence) - max_evidence
            self.evidence = self.evidence[extra:]
            self.dropped_evidence += extra

    def to_dict(self) -> dict[str, Any]:
        return {
            "changes": [c.to_dict() for c in self.changes],
            "dropped_changes": self.dropped_changes,
            "evidence": [{"id": e.id, "time": e.time, "source": e.source} for e in self.evidence],
            "dropped_evidence": self.dropped_evidence,
        }

    @classmethod
    def from_model(cls, m) -> History:
        return cls(
            changes=[Change.from_model(c) for c in m.changes],
            dropped_changes=m.dropped_changes,
            evidence=[AppliedSearch(e.id, e.time, e.source) for e in m.evidence],
            dropped_evidence=m.dropped_evidence,
        )
