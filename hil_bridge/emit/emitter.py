"""Run one instrument profile through the canned dive: the messages it sends and the truth behind each.

:func:`dive_messages` yields ``(Emitted, truth)`` pairs in time order; :func:`emit_dive` writes them
(bytes to a file or stdout, CAN frames as candump lines or a python-can log, truth as CSV) for
``hil-bridge emit``.
"""

from __future__ import annotations

import contextlib
import csv
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from hil_bridge.emit.canned_dive import DiveSpec, DiveTruth, dive_truth, slant_range, truth_row
from hil_bridge.errors import ConfigError
from hil_bridge.instruments import Emitted, InstrumentProfile, InstrumentStream, load_instrument, sensor_config_class
from sim_core.clock import NS_PER_S
from sim_core.samples import (
    AltimeterSample,
    DvlSample,
    GpsSample,
    UsblSample,
)
from sim_core.sensors import SENSOR_KINDS, Sensor, UsblSensor

__all__ = [
    "CAN_SUFFIXES", "KIND_OF_SAMPLE", "TRUTH_COLUMNS", "EmitReport", "dive_messages", "emit_dive", "sample_valid",
    "sensor_samples",
]

KIND_OF_SAMPLE: dict[type, str] = {k.sample: name for name, k in SENSOR_KINDS.items() if name != "truth"}
"""Which sensor of the canned dive produces each sample class."""

TRUTH_COLUMNS = (
    "t_s", "message", "valid", "lat_deg", "lon_deg", "north_m", "east_m", "depth_m", "pressure_dbar",
    "heading_deg", "pitch_deg", "roll_deg", "vel_north_m_s", "vel_east_m_s", "vel_down_m_s", "vel_fwd_m_s",
    "vel_stbd_m_s", "vel_body_down_m_s", "sog_m_s", "cog_deg", "seabed_depth_m", "altitude_m", "range_m",
    "usbl_range_m", "usbl_bearing_deg",
)
"""Columns of the truth CSV: one row per message; ``valid`` says whether the sample behind it was
(a GPS fix, DVL bottom lock, an altimeter return); ``range_m`` is the true slant range along an
altimeter's beam (empty for other instruments)."""


CAN_SUFFIXES = (".asc", ".blf", ".csv", ".log", ".trc")
"""What ``--out`` of a CAN instrument may end in: python-can's log formats, ``.log`` as candump lines."""
_CANDUMP_SUFFIXES = (".log", ".txt", "")


def sample_valid(sample: Any) -> bool:
    """Whether a sample carries a measurement (GPS fix, bottom lock, altimeter return, USBL fix)."""
    if isinstance(sample, GpsSample):
        return sample.fix_quality > 0
    if isinstance(sample, DvlSample):
        return sample.bottom_valid
    if isinstance(sample, AltimeterSample | UsblSample):
        return sample.valid
    return True


@dataclass
class EmitReport:
    messages: int = 0
    bytes: int = 0
    duration_s: float = 0.0


def sensor_samples(kind: str, config: Any, truth: DiveTruth, rng: np.random.Generator) -> dict[int, Any] | None:
    """Every sample the sensor model ``kind`` of :mod:`sim_core.sensors` makes over the dive, by ``t_ns``.

    None when :mod:`sim_core` has no model of that kind (the canned dive's own measurements stand in).
    """
    entry = SENSOR_KINDS.get(kind)
    sensor_cls = entry.sensor if entry is not None else None
    if sensor_cls is None or config is None:
        return None
    if kind == "usbl":
        # the transceiver is on the vessel; the glider carries transponder 1
        sensor: Sensor[Any, Any] = UsblSensor(kind, config, rng, targets={"glider": 1})
        view = truth.vessel_view()
    else:
        sensor = sensor_cls(kind, config, rng)
        view = truth.block_view()
    sensor.start(0)
    batch = sensor.sample_block(view)
    return {int(s.t_ns): s for s in batch}


def dive_messages(
    profile: InstrumentProfile, *, duration_s: float | None = None, seed: int = 0, truth: DiveTruth | None = None
) -> Iterator[tuple[Emitted, dict[str, float]]]:
    """Every message ``profile`` sends during the canned dive, each with the truth at its time."""
    truth = truth if truth is not None else dive_truth(DiveSpec(), duration_s)
    stream = InstrumentStream(profile)
    rng = np.random.default_rng(seed)
    kinds = {st: KIND_OF_SAMPLE[st] for st in stream.sample_types if st in KIND_OF_SAMPLE}
    missing = stream.sample_types - set(kinds)
    if missing:
        raise ConfigError(f"{profile.source}: no sensor of the canned dive makes {sorted(t.__name__ for t in missing)}")
    # the sensor models of sim_core where they exist: the profile's own sensor with its validated
    # [sensor] config, any other sample kind a codec takes with that model's defaults at the same rate
    real: dict[type, dict[int, Any]] = {}
    for st, kind in kinds.items():
        cfg_cls = sensor_config_class(kind)
        if kind == profile.sensor_kind:
            config = profile.sensor_config
        else:
            config = cfg_cls.from_dict({"rate_hz": profile.rate_hz}, profile.source) if cfg_cls else None
        got = sensor_samples(kind, config, truth, rng) if config is not None else None
        if got is None:
            raise ConfigError(f"{profile.source}: sim_core has no {kind} sensor model for the canned dive")
        real[st] = got
    end_s = float(truth.t_s[-1])
    n_epochs = math.floor(end_s * profile.rate_hz + 1e-9) + 1
    for e in range(n_epochs):
        t_s = e / profile.rate_hz
        t_ns = round(t_s * NS_PER_S)
        k = truth.index(t_s)
        samples: dict[type, Any] = {}
        for st in kinds:
            s = real[st].get(t_ns)
            if s is not None:
                samples[st] = s
        tr: dict[str, float] = truth_row(truth, k)
        if profile.polled:
            request = profile.poll_commands[0]
            reply = stream.answer(request, samples)
            if reply is not None:
                sample = next(iter(samples.values()), None)
                yield Emitted(t_ns, profile.messages[0].name, reply, sample), tr
            continue
        for em in stream.on_sample(t_ns, samples):
            yield em, tr


def _true_range(profile: InstrumentProfile, truth: DiveTruth, k: int) -> float:
    """The altimeter's true slant range along its (tilted) beam from the true position."""
    if profile.sensor_kind != "altimeter":
        return math.nan
    tilt = math.radians(float(getattr(profile.sensor_config, "tilt_deg", 0.0) or 0.0))
    return slant_range(truth, k, np.array([math.sin(tilt), 0.0, math.cos(tilt)]), 1000.0)


def _open_out(out: str) -> tuple[IO[bytes], bool]:
    if out == "-":
        return sys.stdout.buffer, False
    try:
        return open(out, "wb"), True
    except OSError as exc:
        raise ConfigError(f"--out: cannot write {out}: {exc.strerror}") from None


def _can_messages(data: Any) -> list[Any]:
    """The python-can messages behind one CAN 'message' (fast packets are several frames)."""
    import can

    if isinstance(data, can.Message):
        return [data]
    if isinstance(data, list | tuple) and all(isinstance(m, can.Message) for m in data):
        return list(data)
    raise ConfigError(f"CAN codec returned {type(data).__name__}, expected python-can messages")


def emit_dive(
    profile_name: str, *, out: str = "-", truth: str | None = None, duration_s: float | None = None, seed: int = 0
) -> EmitReport:
    """Write the dive's stream of one instrument (see :mod:`hil_bridge.commands.emit`)."""
    profile = load_instrument(profile_name)
    suffix = Path(out).suffix.lower()
    if profile.is_can and out != "-" and suffix not in (*CAN_SUFFIXES, *_CANDUMP_SUFFIXES):
        # checked before any file is created: a refused run leaves nothing behind
        raise ConfigError(f"--out {out}: a CAN instrument writes a CAN log; use one of "
                          f"{' '.join(CAN_SUFFIXES)} (or - for candump lines on stdout), got {suffix or 'no suffix'!r}")
    spec = DiveSpec()
    report = EmitReport()
    truth_f = None
    writer = None
    created: list[Path] = []
    if truth is not None:
        try:
            truth_f = open(truth, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed below
            created.append(Path(truth))
        except OSError as exc:
            raise ConfigError(f"--truth: cannot write {truth}: {exc.strerror}") from None
        writer = csv.writer(truth_f)
        writer.writerow(TRUTH_COLUMNS)
    can_logger = None
    use_can_logger = profile.is_can and out != "-" and suffix not in _CANDUMP_SUFFIXES
    fh: IO[bytes] | None = None
    close_fh = False
    ok = False
    try:
        if use_can_logger:
            import can

            can_logger = can.Logger(out)
        else:
            fh, close_fh = _open_out(out)
        if out != "-":
            created.append(Path(out))
        truth_obj = dive_truth(spec, duration_s)
        report.duration_s = truth_obj.duration_s
        for em, tr in dive_messages(profile, seed=seed, truth=truth_obj):
            report.messages += 1
            if profile.is_can:
                for msg in _can_messages(em.data):
                    msg.timestamp = em.t_ns / NS_PER_S
                    msg.channel = "can0"
                    report.bytes += len(msg.data)
                    if can_logger is not None:
                        can_logger.on_message_received(msg)
                    else:
                        assert fh is not None
                        fh.write(_candump_line(msg).encode("ascii"))
            else:
                assert fh is not None
                fh.write(em.data)
                report.bytes += len(em.data)
            if writer is not None:
                row = dict(tr)
                row["pressure_dbar"] = _pressure(tr)
                row["range_m"] = _true_range(profile, truth_obj, truth_obj.index(tr["t_s"]))
                writer.writerow(
                    [f"{em.t_ns / NS_PER_S:.3f}", em.message, int(sample_valid(em.sample))]
                    + [_fmt(row.get(c, math.nan)) for c in TRUTH_COLUMNS[3:]]
                )
        ok = True
    finally:
        if can_logger is not None:
            can_logger.stop()
        if fh is not None:
            with contextlib.suppress(OSError):  # a reader that went away (BrokenPipeError) is handled above us
                fh.flush()
            if close_fh:
                fh.close()
        if truth_f is not None:
            truth_f.close()
        if not ok:  # nothing half-written: a failed emit removes the files it created
            for p in created:
                with contextlib.suppress(OSError):
                    p.unlink()
    return report


def _pressure(tr: dict[str, float]) -> float:
    import gsw

    return float(gsw.p_from_z(-tr["depth_m"], tr["lat_deg"]))


def _fmt(v: float) -> str:
    return "" if isinstance(v, float) and math.isnan(v) else f"{v:.9g}"


def _candump_line(msg: Any) -> str:
    """``(1.000000) can0 09F80102#0011223344556677`` as ``candump -L`` writes it."""
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    return f"({msg.timestamp:.6f}) can0 {ident}#{bytes(msg.data).hex().upper()}\n"
