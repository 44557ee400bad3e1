"""Every real capture in shared/data/real/nmea, as its README says.

* The gpsd logs: our parser accepts exactly the sentences gpsd accepted (the ``.chk`` echoes each one it
  decoded), and the positions, times, altitudes, speeds and tracks of gpsd's TPV reports are what our
  messages say (the latest valid value of each, the way a client accumulates them over a cycle).
* ``nmea-fuzzy-cases.log``: long (85-93 byte), LF-only RTK sentences with 8-decimal minutes, accepted.
* The truncated checksum ``*7`` in garmin48.log and the malformed pynmeagps logs: rejected and counted,
  the good sentences around them still parsed (counts asserted against an independent XOR check).
* The binary u-blox and Trimble logs: no sentence, no exception.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest
from nmea_helpers import xor_checksum

from hil_bridge.codecs import nmea0183 as nm
from hil_bridge.codecs.nmea_framing import RawSentence
from hil_bridge.errors import DecodeError

GPSD_LOGS = ["garmin15x.log", "garmin48.log", "GPSmap-76S.log", "bu353-glonass.log", "nmea-fuzzy-cases.log"]


def feed_in_chunks(data: bytes, size: int) -> tuple[list[Any], nm.NmeaParser]:
    p = nm.make_parser()
    out: list[Any] = []
    for i in range(0, len(data), size):
        out += p.feed(data[i : i + size])
    return out, p


def independently_good(data: bytes) -> tuple[int, int]:
    """(good, bad) candidate sentences by a regex and a plain XOR check written separately from the codec.

    A candidate is a ``$`` run up to the next LF with no other ``$`` inside (how sentences sit in a stream
    that may hold binary frames); good means ``*hh`` in uppercase hex equal to the XOR, and an address.
    """
    good = bad = 0
    for cand in re.findall(rb"\$[^$\n]*\n", data):
        m = re.fullmatch(rb"\$([A-Za-z0-9]+,[^*]*)\*([0-9A-F]{2})\r?\n", cand)
        ok = m is not None and int(m.group(2), 16) == xor_checksum(cand) and cand.isascii()
        good += ok
        bad += not ok
    return good, bad


def chk_records(path: Path) -> list[tuple[bytes, list[dict[str, Any]]]]:
    """The .chk as (sentence, reports gpsd printed after it)."""
    out: list[tuple[bytes, list[dict[str, Any]]]] = []
    for line in path.read_bytes().splitlines():
        if line.startswith(b"$"):
            out.append((line.rstrip(b"\r"), []))
        elif line.startswith(b"{"):
            out[-1][1].append(json.loads(line))
    return out


def iso_ns(s: str) -> int:
    t = dt.datetime.fromisoformat(s.replace("Z", "+00:00"))
    return round(t.timestamp() * 1e6) * 1000


@pytest.mark.parametrize("name", GPSD_LOGS)
def test_gpsd_logs_decode_to_what_gpsd_reported(real_data: Path, name: str) -> None:
    log = real_data / "nmea" / name
    data = log.read_bytes()
    assert data.startswith(b"#")  # the comment header is skipped as garbage, not an error
    msgs, parser = feed_in_chunks(data, 7)
    records = chk_records(log.with_suffix(".log.chk"))

    # 1. the same sentences gpsd accepted, in order
    assert [m.raw for m in msgs] == [r[0] for r in records]
    good, bad = independently_good(data)
    assert parser.stats.messages == good == len(msgs)
    assert parser.stats.error_count == bad

    # 2. TPV values against our accumulated state
    state: dict[str, Any] = {}
    compared = {"lat": 0, "time": 0, "alt": 0, "speed": 0, "track": 0}
    tpvs = 0
    for m, (_, reports) in zip(msgs, records, strict=True):
        update_state(state, m)
        for rep in reports:
            if rep.get("class") != "TPV":
                continue
            tpvs += 1
            compare(rep, state, compared)
    # every value gpsd reported was compared (compare() fails if we had nothing to compare it with).
    # Records with nothing to compare, by design: TPVs of mode 1 (no fix) carry no values; GPSmap-76S runs
    # in simulator mode (RMC/GLL status V, GGA quality 8), so gpsd reports the GGA positions (2 TPVs) and
    # no time, speed or track at all; garmin48's altitudes after PGRMZ come from that proprietary sentence
    # (read by the test, above); gpsd leaves track out of most garmin48 reports (3 of 17 carry it).
    keys = {"lat": "lat", "time": "time", "alt": "altMSL", "speed": "speed", "track": "track"}
    for ours, theirs in keys.items():
        assert compared[ours] == sum(1 for _, rs in records for r in rs if r.get("class") == "TPV" and theirs in r)
    assert compared["lat"] >= 2 and tpvs >= 15, (compared, tpvs)
    if name == "nmea-fuzzy-cases.log":
        lengths = [len(m.raw) + 1 for m in msgs]  # with the LF
        assert len(lengths) == 28 and b"\r" not in data  # LF-only
        assert min(lengths) > 82 and max(lengths) <= 93  # every one longer than the standard allows


def update_state(state: dict[str, Any], m: Any) -> None:
    if isinstance(m, RawSentence):
        state["trigger_time"] = None
        if m.address == "PGRMZ" and m.fields[1] == "f":
            # Garmin's proprietary altitude (feet), which gpsd reports as altMSL: not ours to decode,
            # so the test reads it to keep comparing the altitudes after it
            state["alt"] = float(m.fields[0]) * nm.FOOT_M
        return
    t = getattr(m, "utc_s", math.nan)
    state["trigger_time"] = None if math.isnan(t) else t
    if not math.isnan(t):
        state["utc_s"] = t
    if isinstance(m, nm.Rmc | nm.Zda) and m.date is not None:
        state["date"] = m.date
    valid = (isinstance(m, nm.Gga) and (m.fix_quality or 0) > 0) or (isinstance(m, nm.Rmc | nm.Gll) and m.status == "A")
    if valid and not math.isnan(m.lat_deg):
        state["lat"], state["lon"] = m.lat_deg, m.lon_deg
    if isinstance(m, nm.Gga) and valid:
        state["alt"] = m.alt_msl_m
    if (isinstance(m, nm.Rmc) and m.status == "A") or isinstance(m, nm.Vtg):
        if not math.isnan(m.sog_m_s):
            state["speed"] = m.sog_m_s
        if not math.isnan(m.cog_deg):
            state["track"] = m.cog_deg


def compare(rep: dict[str, Any], state: dict[str, Any], compared: dict[str, int]) -> None:
    # gpsd prints lat/lon with 9 decimals (5e-10 deg), alt with 4, speed with 3 (m/s), track with 4
    if "lat" in rep:
        assert abs(rep["lat"] - state["lat"]) <= 1e-9 and abs(rep["lon"] - state["lon"]) <= 1e-9, (rep, state)
        compared["lat"] += 1
    if "time" in rep:
        # the time of the sentence that completed the report, else the latest time, on the latest date
        t = state["trigger_time"] if state.get("trigger_time") is not None else state["utc_s"]
        ours = (state["date"].toordinal() - dt.date(1970, 1, 1).toordinal()) * 86400 + t
        assert abs(iso_ns(rep["time"]) / 1e9 - ours) <= 1e-3, (rep["time"], state)
        compared["time"] += 1
    if "altMSL" in rep:
        assert abs(rep["altMSL"] - state["alt"]) <= 5e-5
        compared["alt"] += 1
    if "speed" in rep:
        assert abs(rep["speed"] - state["speed"]) <= 5e-4 + 1e-9
        compared["speed"] += 1
    if "track" in rep:
        assert abs(rep["track"] - state["track"]) <= 5e-5
        compared["track"] += 1


def test_garmin48_truncated_checksum_is_rejected_and_the_rest_parsed(real_data: Path) -> None:
    data = (real_data / "nmea" / "garmin48.log").read_bytes()
    bad = b"$GPGSV,3,1,11,01,78,221,47,03,09,042,00,04,05,242,00,06,04,149,00*7\r\n"
    assert data.count(bad) == 1
    msgs, parser = feed_in_chunks(data, 1)  # byte by byte: the worst case for resynchronisation
    assert dict(parser.stats.errors) == {"malformed checksum": 1}
    assert all(m.raw != bad.rstrip() for m in msgs)
    # the sentence right after it still parses (the next GSV of the same cycle)
    after = data[data.index(bad) + len(bad) :].split(b"\r\n")[0]
    assert any(m.raw == after for m in msgs)
    assert parser.stats.messages == 91  # 92 sentences in the log, one rejected (gpsd's .chk echoes 91)


# (file, good sentences, {reason: count}); good counts by the independent XOR check, reasons by inspection:
# nmeabadck: two RMC lines with XXXXX in the speed field whose checksums are wrong too (*7A);
# nmeabadck2: a VTG with a non-hex checksum '*3)'; BADHDR: '$&bTXT' whose checksum no longer matches;
# mixed: UBX binary around the NMEA; two UBX frames hold a '$' and an LF with no '*' between.
MALFORMED = [
    ("pygpsdata-nmeabadck.log", 1, {"checksum mismatch": 2}),
    ("pygpsdata-nmeabadck2.log", 7, {"malformed checksum": 1}),
    ("pygpsdata-BADHDR.log", 15, {"checksum mismatch": 1}),
    ("pygpsdata-mixed.log", 15, {"missing checksum": 2}),
]


@pytest.mark.parametrize(("name", "good", "errors"), MALFORMED)
def test_malformed_captures_are_rejected_with_counted_errors(
    real_data: Path, name: str, good: int, errors: dict[str, int]
) -> None:
    data = (real_data / "nmea" / "malformed" / name).read_bytes()
    assert independently_good(data)[0] == good
    for size in (1, 5, 64, len(data)):
        msgs, parser = feed_in_chunks(data, size)
        assert len(msgs) == parser.stats.messages == good, size
        assert dict(parser.stats.errors) == errors, size
        for m in msgs:
            assert int(m.raw[-2:], 16) == xor_checksum(m.raw)  # nothing unverified slipped through
    if name == "pygpsdata-mixed.log":
        # the NMEA between the UBX frames is found: GSA with NMEA 4.11 system IDs 1..4
        gsas = [m for m in msgs if isinstance(m, nm.Gsa)]
        assert [g.system_id for g in gsas] == [1, 2, 3, 4, 1, 2, 3, 4]


@pytest.mark.parametrize("name", ["ublox-neo-m8n.log", "trimble-lassen_iq.log"])
def test_binary_logs_yield_no_sentence_and_no_crash(real_data: Path, name: str) -> None:
    data = (real_data / "nmea" / "binary" / name).read_bytes()
    for size in (1, 3, 100, len(data)):
        msgs, parser = feed_in_chunks(data, size)
        assert msgs == [] and parser.stats.messages == 0
        assert parser.stats.bytes_in == len(data)
    # and the strict decode of every line of it fails cleanly
    for line in data.split(b"\n"):
        with pytest.raises(DecodeError):
            nm.decode(line + b"\n")
