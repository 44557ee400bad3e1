"""Codec speed: encode and parse time per message for every registered codec, and NMEA against pynmeagps.

Figures (medians of timeit-style repeats, microseconds per message):

* ``codec_us``: ``{"<protocol>.<message>": {"encode": us, "parse": us}}`` with the codec's default
  options on a representative sample (the canned dive's); ``parse`` is the strict ``decode`` of the
  encoded bytes (CAN codecs: of the frames), or a fresh push parser fed a multi-message burst.
* ``pd0_encode_us_bt_20cells``: one PD0 ensemble with bottom track and 20 cells (goal < 20 us).
* ``nmea_encode_speedup_vs_pynmeagps``: the same GGA + RMC pair from one GPS sample, encoded by ours
  and by pynmeagps ``NMEAMessage(...).serialize()`` (building the message from the sample included on
  both sides, as an emulator must do per sample), side by side in this run (goal >= 3);
  ``nmea_gga_rmc_us`` gives both times and the serialise-only time of a prebuilt pynmeagps message.
"""

from __future__ import annotations

import datetime as _dt
import math
import statistics
import timeit
from collections.abc import Callable
from typing import Any

__all__ = ["median_us", "run"]


def median_us(fn: Callable[[], object], *, number: int, repeat: int) -> float:
    """Median over ``repeat`` runs of the time per call of ``fn`` (``number`` calls a run), in us."""
    runs = timeit.repeat(fn, number=number, repeat=repeat)
    return statistics.median(runs) / number * 1e6


def _codec_us(quick: bool) -> dict[str, dict[str, float]]:
    from hil_bridge.codecs.registry import default_registry
    from hil_bridge.emit.canned_dive import example_samples

    samples = example_samples()
    number, repeat = (200, 3) if quick else (2000, 7)
    out: dict[str, dict[str, float]] = {}
    for codec in default_registry():
        options = codec.default_options()
        for message, enc in codec.encoders.items():
            sample = samples.get(codec.sample_types[message])
            if sample is not None:
                key = f"{codec.name}.{message}"
                out[key] = _one_message(enc, codec, sample, options, number=number, repeat=repeat)
    return out


def _one_message(
    enc: Callable[[Any, Any], Any], codec: Any, sample: Any, options: Any, *, number: int, repeat: int
) -> dict[str, float]:
    from hil_bridge.errors import DecodeError

    def encode() -> object:
        return enc(sample, options)

    data = encode()
    figures = {"encode": round(median_us(encode, number=number, repeat=repeat), 3)}

    def parse() -> object:
        return codec.decode(data, options)

    try:
        parse()
    except DecodeError:
        # a burst of several messages (PD6 "PD6"): the push parser takes it, the strict decode does not
        def parse() -> object:
            return codec.make_parser(options).feed(data)

    figures["parse"] = round(median_us(parse, number=number, repeat=repeat), 3)
    return figures


def _pd0_us(quick: bool) -> float:
    from hil_bridge.codecs.registry import default_registry
    from hil_bridge.emit.canned_dive import example_samples
    from sim_core.samples import DvlSample

    codec = default_registry().get("rdi_pd0")
    options = codec.options_from_dict({"cells": 20, "variant": "explorer_fw34"}, "<bench>")
    sample = example_samples()[DvlSample]
    assert sample.bottom_valid and len(sample.cell_velocities) == 20
    enc = codec.encoder("PD0")
    return median_us(lambda: enc(sample, options), number=300 if quick else 3000, repeat=3 if quick else 7)


def _pynmeagps_pair(sample: Any) -> Callable[[], bytes]:
    """pynmeagps building and serialising GGA + RMC from the same sample as ours."""
    from pynmeagps import GET, NMEAMessage

    def pair() -> bytes:
        utc = _dt.datetime.fromtimestamp(sample.utc_ns / 1e9, tz=_dt.UTC)
        lat, lon = sample.lat_deg, sample.lon_deg
        gga = NMEAMessage(
            "GN", "GGA", GET, time=utc.time(), lat=abs(lat), NS="N" if lat >= 0 else "S", lon=abs(lon),
            EW="E" if lon >= 0 else "W", quality=sample.fix_quality, numSV=sample.num_sats, HDOP=sample.hdop,
            alt=sample.alt_msl_m, altUnit="M", sep=sample.geoid_sep_m, sepUnit="M", diffAge="", diffStation="",
        ).serialize()
        rmc = NMEAMessage(
            "GN", "RMC", GET, time=utc.time(), status="A", lat=abs(lat), NS="N" if lat >= 0 else "S", lon=abs(lon),
            EW="E" if lon >= 0 else "W", spd=sample.sog_m_s * 3600.0 / 1852.0,
            cog="" if math.isnan(sample.cog_deg) else sample.cog_deg, date=utc.date(),
            mv=abs(sample.mag_var_deg), mvEW="E" if sample.mag_var_deg >= 0 else "W", posMode="A",
        ).serialize()
        return gga + rmc

    return pair


def _nmea_vs_pynmeagps(quick: bool) -> dict[str, Any]:
    from hil_bridge.codecs.registry import default_registry
    from hil_bridge.emit.canned_dive import example_samples
    from sim_core.samples import GpsSample

    codec = default_registry().get("nmea0183")
    options = codec.options_from_dict({"talker": "GN", "version": "2.3", "latlon_decimals": 5}, "<bench>")
    sample = example_samples()[GpsSample]
    gga, rmc = codec.encoder("GGA"), codec.encoder("RMC")

    def ours() -> bytes:
        return gga(sample, options) + rmc(sample, options)

    theirs = _pynmeagps_pair(sample)
    from pynmeagps import GET, NMEAMessage

    prebuilt = NMEAMessage("GN", "GGA", GET, time=_dt.time(12, 0, 1), lat=36.8, NS="N", lon=121.9, EW="W",
                           quality=1, numSV=12, HDOP=0.8, alt=1.2, altUnit="M", sep=-32.1, sepUnit="M")
    number, repeat = (200, 3) if quick else (2000, 7)
    # interleave the two so that both see the same machine load
    t_ours: list[float] = []
    t_theirs: list[float] = []
    for _ in range(repeat):
        t_ours.append(median_us(ours, number=number, repeat=1))
        t_theirs.append(median_us(theirs, number=max(number // 10, 20), repeat=1))
    ser = median_us(prebuilt.serialize, number=number, repeat=repeat)
    # the ratio of the reported (rounded) times, so that the figures agree with each other to the digit
    a, b = round(statistics.median(t_ours), 3), round(statistics.median(t_theirs), 3)
    return {
        "nmea_encode_speedup_vs_pynmeagps": round(b / a, 2),
        "nmea_gga_rmc_us": {
            "ours": round(a, 3), "pynmeagps": round(b, 3), "pynmeagps_serialize_only_gga": round(ser, 3),
        },
    }


def run(quick: bool) -> dict[str, Any]:
    """The codec figures for ``hil-bridge bench`` (see the module docstring)."""
    out: dict[str, Any] = {"codec_us": _codec_us(quick)}
    from hil_bridge.codecs.registry import default_registry

    if "rdi_pd0" in default_registry():
        out["pd0_encode_us_bt_20cells"] = round(_pd0_us(quick), 3)
    if "nmea0183" in default_registry():
        out.update(_nmea_vs_pynmeagps(quick))
    return out
