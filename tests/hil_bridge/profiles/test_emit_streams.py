"""``hil-bridge emit`` as a real process: the streams decode cleanly and agree with their truth CSV.

Each profile is emitted once per session (the whole canned dive, about 27 simulated minutes) into a
temporary folder. Every stream is read back by the project's own parser, and the NMEA and PD0 ones
also by an independent parser (pynmea2; adcpreader). Decoded values are compared with the truth
CSV within 6 standard deviations of the sensor noise named in the profile's own ``[sensor]`` table,
plus the wire's quantisation and the sensor's resolution: with a few thousand samples per stream a
6-sigma excursion of Gaussian noise has a probability of about 1e-5 over the whole suite, so a
failure means a real disagreement (wrong sign, frame, unit, scale or time), not bad luck.
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.codecs.registry import default_registry
from hil_bridge.emit.canned_dive import DiveSpec, _beam_dirs_body, dive_truth, slant_range
from hil_bridge.instruments import InstrumentProfile, SerialLink, load_instrument, shipped_instrument_paths

REPO = Path(__file__).resolve().parents[3]
SIX = 6.0
M_PER_DEG_LAT = 111_132.0


@dataclass
class Emitted:
    profile: InstrumentProfile
    data: bytes
    truth: list[dict[str, str]]
    path: Path


_CACHE: dict[str, Emitted] = {}
_RUNNING: dict[str, tuple[subprocess.Popen[str], Path, Path]] = {}
_DIVE: list[Any] = []
PARALLEL = 2
"""Emit processes run at once (the CI machine has 2 cores): the whole-dive emits dominate this file's time."""


@pytest.fixture(scope="module", autouse=True)
def _reap_emits() -> Iterator[None]:
    """Emits started ahead but never used (a test run cut short) are stopped, not left behind."""
    yield
    for proc, _, _ in _RUNNING.values():
        proc.kill()
        proc.wait()
    _RUNNING.clear()


def dive() -> Any:
    """The canned dive's truth (flown once per session)."""
    if not _DIVE:
        _DIVE.append(dive_truth())
    return _DIVE[0]


def _start(key: str, name: str, extra: tuple[str, ...], tmp_path_factory: pytest.TempPathFactory) -> None:
    d = tmp_path_factory.mktemp(name)
    suffix = ".asc" if "--asc" in extra else ".log" if load_instrument(name).is_can else ".bin"
    args = tuple(e for e in extra if e != "--asc")
    out, truth = d / f"stream{suffix}", d / "truth.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil_bridge.cli", "emit", name, "--out", str(out), "--truth", str(truth),
         "--seed", "7", *args],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    _RUNNING[key] = (proc, out, truth)


def emit(name: str, tmp_path_factory: pytest.TempPathFactory, *extra: str) -> Emitted:
    """Run ``hil-bridge emit NAME`` as a subprocess (once per name and arguments).

    The first call also starts the other shipped profiles' emits in the background, ``PARALLEL`` at a
    time, so that the later tests find their streams ready.
    """
    key = " ".join((name, *extra))
    if key in _CACHE:
        return _CACHE[key]
    if key not in _RUNNING:
        _start(key, name, extra, tmp_path_factory)
    queue = [p.stem for p in shipped_instrument_paths() if p.stem not in _RUNNING and p.stem not in _CACHE]
    while queue and sum(1 for p, _, _ in _RUNNING.values() if p.poll() is None) < PARALLEL:
        nxt = queue.pop(0)
        _start(nxt, nxt, (), tmp_path_factory)
    proc, out, truth = _RUNNING.pop(key)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    with truth.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    _CACHE[key] = Emitted(load_instrument(name), out.read_bytes(), rows, out)
    return _CACHE[key]


def parse_all(em: Emitted) -> list[Any]:
    """The stream through the project's own parser, fed in uneven chunks; zero errors required."""
    codec = em.profile.codec()
    parser = codec.make_parser(em.profile.options)
    msgs: list[Any] = []
    data = em.data
    i = 0
    step = 1
    while i < len(data):
        msgs += parser.feed(data[i : i + step])
        i += step
        step = step % 997 + 13  # chunk sizes that split messages everywhere
    assert parser.stats.error_count == 0, parser.stats
    assert parser.stats.bytes_dropped == 0, parser.stats
    return msgs


def f(row: dict[str, str], key: str) -> float:
    return float(row[key]) if row[key] != "" else math.nan


def angle_diff(a: float, b: float) -> float:
    return (a - b + 180.0) % 360.0 - 180.0


# ---------------------------------------------------------------- every shipped profile


@pytest.mark.parametrize("name", [p.stem for p in shipped_instrument_paths()])
def test_every_profile_emits_a_stream_its_parser_reads_without_error(
    name: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    em = emit(name, tmp_path_factory)
    if em.profile.is_can:
        pytest.skip("CAN profiles are checked frame by frame in test_can_profile_*")
    msgs = parse_all(em)
    assert len(msgs) == len(em.truth) > 0, "one truth row per message"
    t = [float(r["t_s"]) for r in em.truth]
    assert t == sorted(t), "messages in time order"
    end = dive().duration_s
    if em.profile.sensor_kind == "usbl":
        # the vessel hears the transponder only while the glider is under water: until it surfaces
        end = max(float(t) for t, d in zip(dive().t_s, dive().ned_m[:, 2], strict=True) if d >= 0.5)
    assert t[-1] >= end - 1.0 / em.profile.rate_hz - 1e-6, "the whole dive by default"
    if isinstance(em.profile.link, SerialLink):
        # the instrument's real baud rate must carry its stream (8N1: 10 bits a byte), with 10 % spare
        rate = len(em.data) / max(t[-1], 1.0)
        assert rate < 0.9 * em.profile.link.bytes_per_s, f"{rate:.0f} B/s does not fit {em.profile.link}"


def test_duration_limits_the_stream(tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit("garmin-gps16x", tmp_path_factory, "--duration", "60s")
    t = [float(r["t_s"]) for r in em.truth]
    assert t[0] == 0.0 and t[-1] == 60.0
    assert len(parse_all(em)) == len(em.truth)


# ---------------------------------------------------------------- GPS


@pytest.mark.parametrize("name", ["ublox-m8n", "garmin-gps16x"])
def test_gps_stream_agrees_with_pynmea2_and_truth_and_fixes_only_at_surface(
    name: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    import pynmea2

    em = emit(name, tmp_path_factory)
    ours = parse_all(em)
    lines = em.data.split(b"\r\n")
    assert lines[-1] == b"" and len(lines) - 1 == len(em.truth)
    cfg = em.profile.sensor_config
    decimals = em.profile.options.latlon_decimals
    q_m = 0.5 * 10.0**-decimals / 60.0 * M_PER_DEG_LAT  # half the last digit of the minutes
    tol_m = SIX * cfg.horizontal_std_m + q_m
    spec = DiveSpec()
    fix_t: list[float] = []
    for line, msg, row in zip(lines, ours, em.truth, strict=False):
        ref = pynmea2.parse(line.decode("ascii"), check=True)  # raises on any error
        assert ref.sentence_type == row["message"]
        if row["message"] != "GGA":
            continue
        t_s = f(row, "t_s")
        # the UTC printed is the dive start plus the simulation time
        utc_s = (spec.start_utc_ns // 1_000_000_000 + round(t_s)) % 86400
        assert msg.utc_s == pytest.approx(utc_s, abs=0.01)
        has_fix = bool(msg.fix_quality)
        assert has_fix == (int(ref.gps_qual or 0) > 0)
        assert has_fix == (row["valid"] == "1")
        if not has_fix:
            assert math.isnan(msg.lat_deg) and ref.lat == "" and ref.lon == "", "no fix: empty position fields"
            continue
        fix_t.append(t_s)
        assert f(row, "depth_m") <= cfg.max_depth_m, "a fix only with the antenna out of the water"
        for lat, lon in ((msg.lat_deg, msg.lon_deg), (ref.latitude, ref.longitude)):
            dn = (lat - f(row, "lat_deg")) * M_PER_DEG_LAT
            de = (lon - f(row, "lon_deg")) * M_PER_DEG_LAT * math.cos(math.radians(lat))
            assert abs(dn) < tol_m and abs(de) < tol_m, (t_s, dn, de)
        assert msg.lat_deg == pytest.approx(ref.latitude, abs=1e-9)
        assert msg.lon_deg == pytest.approx(ref.longitude, abs=1e-9)
    # the dive starts and ends at the surface: fixes in the first and in the last surface minutes
    # (after the receiver's acquisition time), none while submerged (checked fix by fix above)
    truth = dive()
    under = [float(t) for t, d in zip(truth.t_s, truth.ned_m[:, 2], strict=True) if d > cfg.max_depth_m]
    assert under, "the glider never dived"
    assert fix_t, "no fixes at all"
    assert fix_t[0] <= cfg.acquisition_s + 2.0 and fix_t[0] < under[0]
    assert fix_t[-1] >= dive().duration_s - 2.0 and fix_t[-1] > under[-1]
    assert under[0] > 60.0 and dive().duration_s - under[-1] > 60.0, "minutes at the surface at both ends"


def test_compass_hdt_hdg_agree_with_truth_and_pynmea2(tmp_path_factory: pytest.TempPathFactory) -> None:
    import pynmea2

    em = emit("airmar-h2183", tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    tol = SIX * cfg.heading_std_deg + cfg.resolution_deg + 0.05  # 0.05: one decimal on the wire
    lines = em.data.split(b"\r\n")[:-1]
    n_hdt = 0
    for line, msg, row in zip(lines, ours, em.truth, strict=True):
        ref = pynmea2.parse(line.decode("ascii"), check=True)
        if row["message"] == "HDT":
            n_hdt += 1
            assert abs(angle_diff(msg.heading_true_deg, f(row, "heading_deg"))) < tol
            assert float(ref.heading) == pytest.approx(msg.heading_true_deg, abs=1e-9)
        else:
            true = msg.heading_mag_deg + msg.deviation_deg + msg.variation_deg
            assert abs(angle_diff(true, f(row, "heading_deg"))) < tol + 0.1
            assert float(ref.heading) == pytest.approx(msg.heading_mag_deg, abs=1e-9)
    assert n_hdt == len(em.truth) // 2


# ---------------------------------------------------------------- DVL (PD0)


@pytest.mark.parametrize("name", ["rdi-explorer-pd0", "rdi-pathfinder-pd0"])
def test_pd0_stream_agrees_with_adcpreader_and_truth_with_bottom_lock(
    name: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    em = emit(name, tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    # earth-frame noise of a Janus solution: at most sqrt(2) / (2 sin 30deg) = 1.41 times the per-beam noise
    tol_v = SIX * 1.5 * cfg.velocity_std_m_s + cfg.velocity_resolution_m_s + 0.0005
    tol_r = SIX * cfg.range_std_m + cfg.range_resolution_m + 0.005
    truth = dive()
    beams = _beam_dirs_body(cfg.beam_angle_deg)
    locked = 0
    for ens, row in zip(ours, em.truth, strict=True):
        bt = ens.bottom_track
        vl = ens.variable
        assert abs(angle_diff(vl.heading_deg, f(row, "heading_deg"))) <= 0.0051
        assert vl.pitch_deg == pytest.approx(f(row, "pitch_deg"), abs=0.0051)
        assert vl.roll_deg == pytest.approx(f(row, "roll_deg"), abs=0.0051)
        assert vl.depth_m == pytest.approx(f(row, "depth_m"), abs=0.051)  # decimetres on the wire
        if row["valid"] != "1":
            assert all(math.isnan(v) for v in bt.velocity_m_s)
            continue
        locked += 1
        # PD0 bottom track is the bottom moving past the instrument: minus the vehicle's velocity
        east, north, up, _err = bt.velocity_m_s
        assert -east == pytest.approx(f(row, "vel_east_m_s"), abs=tol_v)
        assert -north == pytest.approx(f(row, "vel_north_m_s"), abs=tol_v)
        assert -up == pytest.approx(-f(row, "vel_down_m_s"), abs=tol_v)
        k = truth.index(f(row, "t_s"))
        for r, b in zip(bt.range_m, beams, strict=True):
            assert r == pytest.approx(slant_range(truth, k, b, 500.0), abs=tol_r)
        assert len(ens.velocity_m_s) == em.profile.options.cells
    assert locked / len(ours) > 0.7, "the DVL holds bottom lock for most of the dive"

    # adcpreader, independently, reads the same file to the same values
    from adcpreader.rdi_reader import PD0

    path = tmp_path_factory.mktemp("adcp") / "x.pd0"
    path.write_bytes(em.data)
    theirs = list(PD0().ensemble_generator_per_file(str(path)))
    assert len(theirs) == len(ours)
    for mine, ref in zip(ours[::25], theirs[::25], strict=True):
        vl, bt = ref["variable_leader"], ref["bottom_track"]
        assert vl["Ensnum"] == mine.ensemble
        assert vl["Heading"] == pytest.approx(mine.variable.heading_deg, abs=1e-6)
        assert vl["Pitch"] == pytest.approx(mine.variable.pitch_deg, abs=1e-6)
        assert vl["Roll"] == pytest.approx(mine.variable.roll_deg, abs=1e-6)
        for i in range(4):
            v = mine.bottom_track.velocity_m_s[i]
            ref_v = bt[f"BTVel{i + 1}"]
            assert (math.isnan(v) and ref_v == pytest.approx(-32.768)) or ref_v == pytest.approx(v, abs=1e-9)
            r = mine.bottom_track.range_m[i]
            assert (math.isnan(r) and bt[f"Range{i + 1}"] == 0) or bt[f"Range{i + 1}"] == pytest.approx(r, abs=1e-9)


# ---------------------------------------------------------------- altimeters


@pytest.mark.parametrize(("name", "wire_q"), [("tritech-pa500", 0.0005), ("valeport-va500", 0.0005),
                                             ("benthos-psa916", 0.005)])
def test_altimeter_ranges_agree_with_truth(name: str, wire_q: float, tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit(name, tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    tol = SIX * cfg.range_std_m + cfg.resolution_m + wire_q
    valid = 0
    for msg, row in zip(ours, em.truth, strict=True):
        true = f(row, "range_m")
        in_range = cfg.min_range_m + tol < true < cfg.max_range_m - tol
        if msg.valid:
            valid += 1
            assert msg.range_m == pytest.approx(true, abs=tol)
        elif in_range:
            pytest.fail(f"no echo at a true range of {true} m")
    assert valid / len(ours) > 0.5


def test_polled_altimeter_stream_is_its_replies(tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit("tritech-pa500-polled", tmp_path_factory)
    ours = parse_all(em)
    # polled once a second with "Z": one reply per poll, nothing else
    assert len(ours) == math.floor(dive().duration_s) + 1
    assert all(m.address == "" and m.kind == "RANGE" for m in ours)


# ---------------------------------------------------------------- pressure and CTD


def _pressure_tol(em: Emitted, wire_q: float) -> float:
    cfg = em.profile.sensor_config
    return SIX * cfg.std_dbar + cfg.resolution_dbar + wire_q


@pytest.mark.parametrize(("name", "wire_q"), [("paroscientific-digiquartz", 0.0001 * 0.6895),
                                             ("keller-s30", 1e-5), ("valeport-miniips", 0.005)])
def test_pressure_streams_agree_with_truth(name: str, wire_q: float, tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit(name, tmp_path_factory)
    ours = parse_all(em)
    tol = _pressure_tol(em, wire_q)
    atm = em.profile.sensor_config.atmosphere_dbar
    for msg, row in zip(ours, em.truth, strict=True):
        if name == "keller-s30":
            assert msg.is_reply and msg.channel in (None, 1)
            p = msg.value * 10.0 - atm  # bar absolute on the wire
        elif name == "paroscientific-digiquartz":
            p = msg.absolute_dbar - atm
        else:
            p = msg.pressure_dbar
        assert p == pytest.approx(f(row, "pressure_dbar"), abs=tol)


def test_polled_pressure_answers_only_its_poll() -> None:
    from hil_bridge.instruments import InstrumentStream
    from sim_core.samples import PressureSample

    sample: dict[type, Any] = {PressureSample: PressureSample(0, 20.0, 19.8)}
    for name in ("paroscientific-digiquartz", "keller-s30"):
        prof = load_instrument(name)
        stream = InstrumentStream(prof)
        reply = stream.answer(prof.poll_commands[0], sample)
        assert reply is not None
        decoded = prof.codec().decode(reply, prof.options)
        assert decoded.raw == reply
        assert stream.answer(b"garbage\r\n", sample) is None


def test_ctd_stream_agrees_with_truth(tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit("seabird-sbe37", tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    tol_p = SIX * cfg.pressure_std_dbar + 0.0005
    for msg, row in zip(ours, em.truth, strict=True):
        assert msg.pressure_dbar == pytest.approx(f(row, "pressure_dbar"), abs=tol_p)
        assert msg.temperature_c == pytest.approx(cfg.temperature_c, abs=SIX * cfg.temperature_std_c + 0.00005)
        assert msg.salinity_psu == pytest.approx(cfg.salinity_psu, abs=0.05)


def test_registry_has_a_codec_for_every_shipped_profile() -> None:
    reg = default_registry()
    for p in shipped_instrument_paths():
        assert load_instrument(p).protocol in reg


# ---------------------------------------------------------------- NMEA 2000


def can_frames(em: Emitted) -> list[Any]:
    """The CAN log read back by python-can's own reader (candump -L lines, or .asc)."""
    import can

    return list(can.LogReader(str(em.path)))


@pytest.mark.parametrize("name", ["garmin-gps19x-n2k", "airmar-h2183-n2k", "airmar-dst810-n2k"])
def test_can_profile_frames_decode_by_ours_and_nmea2000_and_agree_with_truth(
    name: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from nmea2000.decoder import NMEA2000Decoder

    em = emit(name, tmp_path_factory)
    frames = can_frames(em)
    assert frames and all(f.is_extended_id and f.dlc == 8 for f in frames)
    codec = em.profile.codec()
    parser: Any = codec.make_parser(em.profile.options)  # fed python-can frames, not bytes
    ours = parser.feed(frames)
    assert parser.stats.error_count == 0 and len(ours) == len(em.truth)
    dec = NMEA2000Decoder()
    theirs = [m for m in (dec.decode(f) for f in frames) if m is not None]
    assert len(theirs) == len(ours), "the nmea2000 package completes every message we sent"
    assert [m.PGN for m in theirs] == [m.pgn for m in ours]
    cfg = em.profile.sensor_config
    fixes = 0
    for msg, ref, row in zip(ours, theirs, em.truth, strict=True):
        assert str(msg.pgn) == row["message"]
        v = msg.values
        ref_v = {fl.id: fl.raw_value for fl in ref.fields}
        if msg.pgn == 129025 and v["latitude"] is not None:
            fixes += 1
            assert f(row, "depth_m") <= cfg.max_depth_m
            tol_deg = (SIX * cfg.horizontal_std_m + 0.01) / M_PER_DEG_LAT  # 1e-7 deg on the wire: 1 cm
            assert v["latitude"] == pytest.approx(f(row, "lat_deg"), abs=tol_deg)
            assert v["longitude"] == pytest.approx(f(row, "lon_deg"), abs=tol_deg / math.cos(math.radians(37.0)))
            assert ref_v["latitude"] == pytest.approx(v["latitude"], abs=1e-9)
        elif msg.pgn == 127250:
            tol = SIX * cfg.heading_std_deg + cfg.resolution_deg + math.degrees(0.5e-4)
            assert abs(angle_diff(v["heading"], f(row, "heading_deg"))) < tol
            assert math.degrees(ref_v["heading"]) == pytest.approx(v["heading"], abs=0.01)
        elif msg.pgn == 128267 and v["depth"] is not None:
            tol = SIX * cfg.range_std_m + cfg.resolution_m + 0.005
            assert v["depth"] == pytest.approx(f(row, "range_m"), abs=tol)
            assert ref_v["depth"] == pytest.approx(v["depth"], abs=1e-9)
    if name == "garmin-gps19x-n2k":
        assert fixes > 0
        # own rates: 129025 at 10 Hz, 129026 at 4 Hz, 129029 at 1 Hz
        counts = {pgn: sum(1 for m in ours if m.pgn == pgn) for pgn in (129025, 129026, 129029)}
        dur = dive().duration_s
        assert counts[129025] == pytest.approx(10 * dur, abs=2)
        assert counts[129026] == pytest.approx(4 * dur, abs=2)
        assert counts[129029] == pytest.approx(dur, abs=2)


def test_can_profile_writes_python_can_formats_by_suffix(tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit("airmar-h2183-n2k", tmp_path_factory, "--duration", "20s", "--asc")
    assert em.path.suffix == ".asc" and em.data.startswith(b"date ")
    frames = can_frames(em)
    assert len(frames) == len(em.truth) == 201
    assert all(fr.arbitration_id & 0x3FFFF00 == 127250 << 8 for fr in frames)


def test_pd6_stream_agrees_with_truth(tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit("rdi-explorer-pd6", tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    tol_v = SIX * 1.5 * cfg.velocity_std_m_s + cfg.velocity_resolution_m_s + 0.0005  # mm/s integers on the wire
    kinds = [m.kind for m in ours]
    assert kinds[:7] == ["SA", "TS", "RA", "BI", "BS", "BE", "BD"], "a PD6 burst in the instrument's order"
    for msg, row in zip(ours, em.truth, strict=True):
        assert msg.kind == row["message"]
        v = msg.values
        if msg.kind == "SA":
            assert abs(angle_diff(v["heading_deg"], f(row, "heading_deg"))) <= 0.0051
            assert v["pitch_deg"] == pytest.approx(f(row, "pitch_deg"), abs=0.0051)
            assert v["roll_deg"] == pytest.approx(f(row, "roll_deg"), abs=0.0051)
        elif msg.kind == "BE" and msg.valid:
            # PD6 reports the vehicle's motion over the bottom (no sign flip, unlike PD0)
            assert v["east_mm_s"] / 1000 == pytest.approx(f(row, "vel_east_m_s"), abs=tol_v)
            assert v["north_mm_s"] / 1000 == pytest.approx(f(row, "vel_north_m_s"), abs=tol_v)
            assert v["up_mm_s"] / 1000 == pytest.approx(-f(row, "vel_down_m_s"), abs=tol_v)
        elif msg.kind == "BS" and msg.valid:
            assert v["longitudinal_mm_s"] / 1000 == pytest.approx(f(row, "vel_fwd_m_s"), abs=tol_v)
            assert v["transverse_mm_s"] / 1000 == pytest.approx(f(row, "vel_stbd_m_s"), abs=tol_v)


# ---------------------------------------------------------------- other DVLs and USBL


@pytest.mark.parametrize("name", ["waterlinked-a50", "waterlinked-a50-tcp", "nortek-dvl1000"])
def test_body_frame_dvl_streams_agree_with_truth(name: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit(name, tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    # Janus solution: horizontal noise sqrt(2) / (2 sin(beam angle)) times the per-beam noise (the vertical
    # is less); plus the sensor's resolution and 1 mm on the wire
    horiz = math.sqrt(2.0) / (2.0 * math.sin(math.radians(cfg.beam_angle_deg)))
    tol = SIX * horiz * cfg.velocity_std_m_s + cfg.velocity_resolution_m_s + 0.0005
    locked = 0
    for msg, row in zip(ours, em.truth, strict=True):
        fwd, stbd, down = f(row, "vel_fwd_m_s"), f(row, "vel_stbd_m_s"), f(row, "vel_body_down_m_s")
        if name == "nortek-dvl1000":
            if math.isnan(msg.velocity_m_s[0]):
                continue
            got = msg.velocity_m_s  # instrument X (beam 1 to 2: starboard), Y (forward), Z (up)
            want = (stbd, fwd, -down)
        else:
            if not msg.valid:
                continue
            got = (msg.vx, msg.vy, msg.vz)  # Water Linked body frame: forward, starboard, down
            want = (fwd, stbd, down)
        locked += 1
        for g, w in zip(got, want, strict=True):
            assert g == pytest.approx(w, abs=tol), (row["t_s"], got, want)
    assert locked / len(ours) > 0.5, "bottom lock for most of the dive"


@pytest.mark.parametrize("name", ["kongsberg-hipap", "ixblue-gaps", "sonardyne-ranger2", "evologics-s2cr-usbl"])
def test_usbl_streams_agree_with_truth(name: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    em = emit(name, tmp_path_factory)
    ours = parse_all(em)
    cfg = em.profile.sensor_config
    vessel_n, vessel_e = DiveSpec().vessel_ne_m
    assert ours, "the vessel sees the glider while it is submerged"
    for msg, row in zip(ours, em.truth, strict=True):
        assert msg.valid
        sigma = cfg.sigma_base_m + cfg.sigma_range_fraction * f(row, "usbl_range_m")
        tol = SIX * sigma + 0.01  # centimetres (or 1e-5 minutes, 2 cm) on the wire
        rel_n, rel_e = f(row, "north_m") - vessel_n, f(row, "east_m") - vessel_e
        if name == "kongsberg-hipap":  # north-up Cartesian: X east, Y north of the transceiver
            assert msg.east_m == pytest.approx(rel_e, abs=tol) and msg.north_m == pytest.approx(rel_n, abs=tol)
            assert msg.depth_m == pytest.approx(f(row, "depth_m"), abs=tol)
        elif name == "evologics-s2cr-usbl":  # E, N, U from the transceiver (at its draft)
            assert msg.east_m == pytest.approx(rel_e, abs=tol) and msg.north_m == pytest.approx(rel_n, abs=tol)
            assert -msg.up_m == pytest.approx(f(row, "depth_m") - cfg.draft_m, abs=tol)
        else:
            dn = (msg.lat_deg - f(row, "lat_deg")) * M_PER_DEG_LAT
            de = (msg.lon_deg - f(row, "lon_deg")) * M_PER_DEG_LAT * math.cos(math.radians(msg.lat_deg))
            assert abs(dn) < tol + 0.01 and abs(de) < tol + 0.01, (dn, de)
            assert msg.depth_m == pytest.approx(f(row, "depth_m"), abs=tol)
