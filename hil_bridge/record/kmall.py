"""``.kmall`` files of a multibeam's pings: what ``--capture`` and ``emit`` write (the codec stays pure).

:class:`KmallWriter` is the piece a run loop plugs in for a multibeam instrument: ``open()`` when the
capture starts, ``write(sample)`` for every :class:`~sim_core.samples.MultibeamSample` the instrument
delivers (or ``write_datagrams(bytes)`` with what its stream already encoded), ``close()`` at the end;
the file is ``<capture>/<instrument>.kmall``, which ``hil-bridge map`` reads.
"""

from __future__ import annotations

from typing import Any

from hil_bridge.codecs.kmall import KmallOptions, encode_iip, encode_iop, encode_mrz, encode_skm, encode_spo, encode_svp
from sim_core.samples import MultibeamSample

__all__ = ["KmallWriter"]


class KmallWriter:
    """Writes the datagrams of one multibeam's pings to a ``.kmall`` file (for ``--capture`` and ``emit``).

    ``open()`` then ``write(sample)`` per ping and ``close()``: the installation and runtime datagrams
    go first, a #SVP whenever the profile changes, then #SPO, #SKM and #MRZ for every ping, the order
    K-Controller logs them in.
    """

    def __init__(self, path: str, options: KmallOptions | None = None) -> None:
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

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> KmallWriter:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
