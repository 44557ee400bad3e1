"""``--capture DIR``: every port's traffic as ``.tap`` files, and the run's time series as CSV.

The capture folder holds (``README.txt`` in it says the same):

* ``<port>.tap``: each port's traffic (instrument ports and the flight-computer link), every item sent,
  received or dropped with its simulation and wall time (:func:`hil_bridge.transports.tap.read_tap`);
* ``truth.csv``: the glider's true state once per control cycle (:data:`~hil_bridge.record.truth.TRUTH_COLUMNS`);
* ``actuators.csv``: the setpoints the flight computer asked for and what the actuators achieved, per cycle,
  each column named with its unit (mm, deg, %: the actuator protocol's and the plots' units);
* ``samples_<instrument>.csv``: every sensor sample an instrument encoded, flat columns (not for a
  multibeam: its pings go to ``<instrument>.kmall``, written by :mod:`hil_bridge.record.kmall`). With
  sample-level faults these are the faulted samples (what the instrument reported, as its bytes say), on
  purpose: the truth is ``truth.csv``, and ``faults.csv`` says where and when the two were made to differ;
* ``faults.csv`` (a run with faults, :mod:`hil_bridge.faults.log`): every injected fault with its time.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TextIO

from hil_bridge.record.truth import ACTUATOR_COLUMNS, TRUTH_COLUMNS, TruthLog, actuator_csv_rows
from hil_bridge.run.peer import ALL_SAMPLES, CycleState, Delivered, Peer, RunContext
from hil_bridge.transports.base import Transport
from hil_bridge.transports.tap import Tap

if TYPE_CHECKING:
    from hil_bridge.run.registry import RunSpec

__all__ = ["CaptureWriter", "make_peers"]

NS = 1_000_000_000
INDEX = """hil-bridge capture folder
=========================

<port>.tap                  each port's traffic: header line HBTAP1, a JSON line {{url, kind}}, then records
                            <qqBI little-endian: t_sim_ns, t_wall_ns (Unix epoch), direction
                            (0 sent, 1 received, 2 dropped), payload length; then the payload (CAN:
                            <IB identifier, extended flag, then the data). Read them with
                            hil_bridge.transports.tap.read_tap(path).
truth.csv                   the glider's true state once per control cycle: {truth}
actuators.csv               per cycle, the setpoints in force (cmd_*) and what the actuators achieved
                            (achieved_*), each column named with its unit (cc, mm, deg, % of full thrust,
                            N, W): {act}
faults.csv                  (a run with faults) every injected fault: t_s, port, fault, level, window, event,
                            detail; `hil-bridge faults list` says what each fault is
samples_<instrument>.csv    every sensor sample an instrument encoded (deliver_t_s first, then the sample's
                            fields flattened: tuples as name_0, name_1, ...); with sample-level faults, the
                            faulted samples (what the instrument reported; the truth is truth.csv); not
                            for a multibeam:
<multibeam>.kmall           its datagrams as sent (Kongsberg KMALL: #IIP #IOP #SVP #SPO #SKM #MRZ)
"""


class CaptureWriter(Peer):
    """Writes the capture folder (see the module docstring)."""

    kind: ClassVar[str] = "capture"
    writes_outputs: ClassVar[bool] = True
    subscriptions = ALL_SAMPLES

    def __init__(self, folder: Path, skip_samples: frozenset[str] = frozenset()) -> None:
        super().__init__("capture")
        self.folder = folder
        self.skip_samples = skip_samples
        """Sensors whose samples get no CSV (a multibeam's 256-beam pings: its .kmall holds them)."""
        self.truth = TruthLog()
        self._files: dict[str, tuple[TextIO, csv.DictWriter[str]]] = {}
        self._taps: list[Tap[Any]] = []

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / "README.txt").write_text(INDEX.format(truth=", ".join(TRUTH_COLUMNS),
                                                             act=", ".join(ACTUATOR_COLUMNS)))
        ctx.transport_hooks.append(self._tap)

    def _tap(self, name: str, t: Transport[Any]) -> Transport[Any]:
        tap: Tap[Any] = Tap(t, self.folder / f"{name}.tap", self.context.sim_clock)
        self._taps.append(tap)
        return tap

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        for it in items:
            if it.sensor in self.skip_samples:
                continue
            self._write_sample(it.sensor, it.t_ns, it.sample)

    def _write_sample(self, name: str, t_ns: int, sample: Any) -> None:
        row: dict[str, Any] = {"deliver_t_s": t_ns / NS}
        for f in dataclasses.fields(sample):
            v = getattr(sample, f.name)
            if isinstance(v, tuple):
                for i, x in enumerate(_flatten(v)):
                    row[f"{f.name}_{i}"] = x
            else:
                row[f.name] = v
        entry = self._files.get(name)
        if entry is None:
            fh = open(self.folder / f"samples_{name}.csv", "w", newline="")  # noqa: SIM115 (closed in close())
            w = csv.DictWriter(fh, fieldnames=list(row), extrasaction="ignore")
            w.writeheader()
            entry = self._files[name] = (fh, w)
        entry[1].writerow(row)

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        self.truth.add(state)

    def summary(self) -> dict[str, Any]:
        return {"capture": str(self.folder)}

    def close(self) -> None:
        for fh, _ in self._files.values():
            fh.close()
        self._files.clear()
        if self.ctx is None:
            return
        with open(self.folder / "truth.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(TRUTH_COLUMNS)
            w.writerows(self.truth.rows(self.ctx.frame, self.ctx.seabed))
        with open(self.folder / "actuators.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(ACTUATOR_COLUMNS)
            w.writerows(actuator_csv_rows(self.truth.actuator_rows))


def _flatten(v: tuple[Any, ...]) -> list[Any]:
    out: list[Any] = []
    for x in v:
        if isinstance(x, tuple):
            out.extend(_flatten(x))
        else:
            out.append(x)
    return out


def make_peers(spec: RunSpec) -> list[Peer]:
    folder = spec.options.capture_dir
    skip = frozenset(s.name for s in spec.rig.instruments if s.profile.sensor_kind == "multibeam")
    return [] if folder is None else [CaptureWriter(folder, skip)]
