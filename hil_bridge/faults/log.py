"""The record of injected faults: every injection is an event with its simulation time.

Events go to ``faults.csv`` as they happen (when the run has a capture directory) and, summed per
scripted window, into the run summary; tests may keep them all in memory (``keep=True``).
"""

from __future__ import annotations

import csv
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from hil_bridge.faults.script import FaultScript, FaultSpec

__all__ = ["CSV_COLUMNS", "FaultEvent", "FaultLog"]

NS = 1_000_000_000
CSV_COLUMNS = ("t_s", "on", "fault", "level", "window", "event", "detail")
"""faults.csv: simulation time (s after the run's start), port, fault, level, repetition of the timeline,
``inject`` (one damaged sample, message or frame), ``start``/``end`` (a port closed and reopened), detail."""


@dataclass(frozen=True)
class FaultEvent:
    """One injection: ``t_ns`` simulation time after the run's start."""

    t_ns: int
    on: str
    fault: str
    level: str
    window: int
    event: str
    detail: str

    def row(self) -> list[str]:
        return [f"{self.t_ns / NS:.6f}", self.on, self.fault, self.level, str(self.window), self.event, self.detail]


class FaultLog:
    """Counts (and optionally keeps and writes) every fault event of a run."""

    def __init__(self, script: FaultScript, *, keep: bool = False, csv_path: Path | None = None) -> None:
        self.script = script
        self.keep = keep
        self.events: list[FaultEvent] = []
        self.counts: Counter[tuple[int, int]] = Counter()
        """(fault index, window) -> injections."""
        self.first_ns: dict[tuple[int, int], int] = {}
        self.last_ns: dict[tuple[int, int], int] = {}
        self.csv_path = csv_path
        self._file: IO[str] | None = None
        self._writer: Any = None
        self.bytes_added: Counter[str] = Counter()
        """Port -> bytes the faults put on the wire that the bridge did not send (garbage, a wrong baud's noise)."""
        self.bytes_removed: Counter[str] = Counter()
        """Port -> bytes of the bridge's messages the faults took away (truncations, bus-off, a closed port)."""
        self.listeners: list[Callable[[FaultEvent], None]] = []
        """Called with every event as it happens (a bag recorder writes them as messages)."""

    def record(self, t_ns: int, spec: FaultSpec, window: int, detail: str = "", event: str = "inject") -> None:
        key = (spec.index, window)
        if event == "inject":
            self.counts[key] += 1
        self.first_ns.setdefault(key, t_ns)
        self.last_ns[key] = t_ns
        ev = FaultEvent(t_ns, spec.on, spec.fault, spec.level, window, event, detail)
        for listener in self.listeners:
            listener(ev)
        if self.keep:
            self.events.append(ev)
        if self.csv_path is not None:
            if self._file is None:
                self.csv_path.parent.mkdir(parents=True, exist_ok=True)
                self._file = self.csv_path.open("w", newline="", encoding="utf-8")
                self._writer = csv.writer(self._file)
                self._writer.writerow(CSV_COLUMNS)
            self._writer.writerow(ev.row())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def summary(self, t_end_s: float) -> dict[str, Any]:
        """Per scripted window up to ``t_end_s``: when it was scripted, what was injected and when."""
        windows: list[dict[str, Any]] = []
        by_fault: Counter[str] = Counter()
        for spec in self.script.faults:
            for w, (a, b) in enumerate(self.script.windows(spec, 0.0, t_end_s)):
                rep = round((a - spec.at_s) / self.script.repeat_s) if self.script.repeat_s else w
                key = (spec.index, rep)
                n = self.counts.get(key, 0)
                by_fault[spec.fault] += n
                row: dict[str, Any] = {"on": spec.on, "fault": spec.fault, "window": rep, "at_s": round(a, 6),
                                       "end_s": round(b, 6), "injected": n}
                if key in self.first_ns:
                    row["first_s"] = round(self.first_ns[key] / NS, 6)
                    row["last_s"] = round(self.last_ns[key] / NS, 6)
                windows.append(row)
        out: dict[str, Any] = {
            "script": self.script.source,
            "injected": sum(self.counts.values()),
            "by_fault": dict(sorted(by_fault.items())),
            "windows": windows if len(windows) <= 200 else windows[:200],
        }
        if len(windows) > 200:
            out["windows_omitted"] = len(windows) - 200
        if self.bytes_added or self.bytes_removed:
            out["bytes_added"] = dict(self.bytes_added)
            out["bytes_removed"] = dict(self.bytes_removed)
        if self.csv_path is not None and self.csv_path.exists():
            out["csv"] = str(self.csv_path)
        return out
