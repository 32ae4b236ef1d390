"""Per-stage device times from profiling events, labelled by stage name."""

from __future__ import annotations

from collections import OrderedDict


class StageTimes:
    """Collects (stage name, event) pairs and reduces them to per-stage statistics."""

    def __init__(self):
        self.events = []

    def record(self, name: str, event) -> None:
        self.events.append((name, event))

    def clear(self) -> None:
        self.events = []

    def summary(self) -> "OrderedDict[str, dict]":
        """stage -> {launches, total_ms, min_ms, max_ms} in first-launch order (events must be complete)."""
        out = OrderedDict()
        for name, event in self.events:
            ms = (event.profile.end - event.profile.start) * 1e-6
            row = out.setdefault(name, {"launches": 0, "total_ms": 0.0, "min_ms": ms, "max_ms": ms})
            row["launches"] += 1
            row["total_ms"] += ms
            row["min_ms"] = min(row["min_ms"], ms)
            row["max_ms"] = max(row["max_ms"], ms)
        return out
