"""``.kmall`` files of a multibeam's pings (the codec stays pure), and the run peer that writes them.

:class:`KmallWriter` writes one file: ``open()``, then ``write(sample)`` for every
:class:`~sim_core.samples.MultibeamSample` (encoding it here) or ``write_datagrams(bytes)`` with what
an instrument stream already encoded, ``close()`` at the end.

:class:`KmallCapture` is the run's peer for every multibeam instrument of a rig (``sensor.kind =
"multibeam"``): a transport hook on the instrument's port appends every datagram the instrument
puts on the wire (one UDP datagram each, after any fault injection: what a logger on the network
would record) to ``<capture>/<instrument>.kmall`` with ``--capture DIR`` (else to the run
directory, as scratch for the summary). At the end of the run its summary carries ``map``: the
coverage, sounding density and difference to the run's DEM of the multibeam's soundings
(:func:`hil_bridge.record.mapping.map_numbers`; ``hil-bridge map DIR`` on the capture grids them
with the DVL and altimeter soundings too, and draws the rasters).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from hil_bridge.codecs.kmall import KmallOptions, encode_iip, encode_iop, encode_mrz, encode_skm, encode_spo, encode_svp
from hil_bridge.run.peer import CycleState, Peer, RunContext
from hil_bridge.transports.base import Transport, Wrapper
from sim_core.samples import MultibeamSample

if TYPE_CHECKING:
    from hil_bridge.run.registry import RunSpec

__all__ = ["MAP_CELL_M", "KmallCapture", "KmallWriter", "make_peers"]

MAP_CELL_M = 5.0
"""The cell of the run summary's map numbers (``hil-bridge map``'s default)."""


class KmallWriter:
    """Writes the datagrams of one multibeam's pings to a ``.kmall`` file (for ``--capture`` and ``emit``).

    ``open()`` then ``write(sample)`` per ping and ``close()``: the installation and runtime datagrams
    go first, a #SVP whenever the profile changes, then #SPO, #SKM and #MRZ for every ping, the order
    K-Controller logs them in.
    """

    def __init__(self, path: str | Path, options: KmallOptions | None = None) -> None:
        self.path = path
        self.options = options or KmallOptions()
        self._fh: Any = None
        self._svp: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self.pings = 0
        self.bytes = 0

    def open(self) -> KmallWriter:
        from hil_bridge.errors import ConfigError

        try:
            self._fh = open(self.path, "wb")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            raise ConfigError(f"cannot write {self.path}: {exc.strerror}") from None
        return self

    def write(self, s: MultibeamSample) -> int:
        """Append one ping's datagrams; returns the bytes written."""
        if self._fh is None:
            raise RuntimeError("KmallWriter.write before open()")
        o = self.options
        out = []
        if self.pings == 0:
            out += [encode_iip(s, o), encode_iop(s, o)]
        svp = (s.svp_depth_m, s.svp_sound_speed_m_s)
        if svp != self._svp and s.svp_depth_m:
            out.append(encode_svp(s, o))
            self._svp = svp
        out += [encode_spo(s, o), encode_skm(s, o), encode_mrz(s, o)]
        data = b"".join(out)
        self._fh.write(data)
        self.pings += 1
        self.bytes += len(data)
        return len(data)

    def write_datagrams(self, data: bytes) -> int:
        """Append datagrams already encoded (an instrument stream's output); returns the bytes written."""
        if self._fh is None:
            raise RuntimeError("KmallWriter.write_datagrams before open()")
        self._fh.write(data)
        self.bytes += len(data)
        return len(data)

    @property
    def is_open(self) -> bool:
        return self._fh is not None

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> KmallWriter:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


class _KmallTap(Wrapper[bytes]):
    """Appends every datagram sent on a multibeam's port to its :class:`KmallWriter`."""

    def __init__(self, inner: Transport[bytes], writer: KmallWriter) -> None:
        super().__init__(inner)
        self.writer = writer

    def send(self, item: bytes) -> bool:
        if self.writer.is_open:
            self.writer.write_datagrams(bytes(item))
        return self.inner.send(item)


class KmallCapture(Peer):
    """``<instrument>.kmall`` for every multibeam of the rig, and the map numbers of the run (module docstring)."""

    kind: ClassVar[str] = "kmall_capture"

    def __init__(self, instruments: Sequence[str], folder: Path | None) -> None:
        super().__init__("kmall")
        self.instruments = tuple(instruments)
        self.folder = folder
        self.writers: dict[str, KmallWriter] = {}
        self._track: list[tuple[float, float]] = []

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        folder = self.folder or ctx.run_dir
        folder.mkdir(parents=True, exist_ok=True)
        for name in self.instruments:
            self.writers[name] = KmallWriter(folder / f"{name}.kmall").open()
        ctx.transport_hooks.append(self._hook)

    def _hook(self, name: str, t: Transport[Any]) -> Transport[Any]:
        w = self.writers.get(name)
        return t if w is None else _KmallTap(t, w)

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        self._track.append((float(state.eta[0]), float(state.eta[1])))

    def summary(self) -> dict[str, Any]:
        from hil_bridge.record.mapping import Soundings, kmall_soundings, map_numbers

        self.close()
        ctx = self.context
        # without --capture the file is the run directory's scratch (removed with it): no path to report
        out: dict[str, Any] = {"kmall": {name: {"file": str(w.path) if self.folder else None, "bytes": w.bytes}
                                         for name, w in self.writers.items()}}
        try:
            if ctx.seabed is None:
                raise ValueError("the run's environment has no DEM to compare the soundings with")
            s = Soundings()
            for w in self.writers.values():
                s.add(f"multibeam:{Path(w.path).name}", *kmall_soundings(Path(w.path)))
            if self._track:
                ne = np.asarray(self._track)
                lat, lon, _ = ctx.frame.to_geodetic(ne[:, 0], ne[:, 1], np.zeros(len(ne)))
                s.track_lat, s.track_lon = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
            out["map"] = map_numbers(s, ctx.seabed, ctx.frame, cell_m=MAP_CELL_M)
        except Exception as exc:  # the map's numbers are a bonus: never lose the summary to them
            out["map"] = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
        return out

    def close(self) -> None:
        for w in self.writers.values():
            w.close()


def make_peers(spec: RunSpec) -> list[Peer]:
    names = [s.name for s in spec.rig.instruments if s.profile.sensor_kind == "multibeam"]
    return [KmallCapture(names, spec.options.capture_dir)] if names else []
