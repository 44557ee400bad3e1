"""Round-trip properties (hypothesis) of the RDI encoders over each field's whole valid range.

encode -> decode compares field by field with the sample, within the wire's quantisation (half a step,
plus 1e-9 for float noise); bad values must come back as nan; and re-encoding the decoded PD0 ensemble
must give the same bytes. Edges are drawn explicitly: -32768 bad markers (nan), heading 359.99 and the
values that round up to 360.00 (-> 0.00), negative zero, ensemble numbers past 65535 (MSB byte), ranges
beyond 655.35 m (range MSB), RTC year and century roll-over.
"""

from __future__ import annotations

import calendar
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_bridge.codecs import rdi_ascii, rdi_pd0, rdi_pd45
from sim_core.samples import DvlSample

NAN = math.nan
EPS = 1e-9
SETTINGS = settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _utc(*parts: int) -> int:
    """ns since the epoch of (year, month, day[, hour, minute, second[, hundredths]])."""
    ymdhms = (*parts[:6], 0, 0, 0)[:6]
    cs = parts[6] if len(parts) > 6 else 0
    return (calendar.timegm(ymdhms) * 100 + cs) * 10_000_000


EDGE_TIMES = [_utc(1999, 12, 31, 23, 59, 59, 99), _utc(2000, 1, 1), _utc(2099, 12, 31, 23, 59, 59, 99),
              _utc(2100, 1, 1), _utc(2024, 2, 29, 12), _utc(1970, 1, 1)]
utc_ns = st.one_of(st.sampled_from(EDGE_TIMES), st.integers(_utc(1970, 1, 1), _utc(2199, 12, 31, 23, 59, 59, 99)))
velocity = st.one_of(st.floats(-32.767, 32.767), st.just(NAN), st.just(-0.0))
vec4 = st.tuples(velocity, velocity, velocity, velocity)
heading = st.one_of(st.floats(0.0, 360.0, exclude_max=True), st.sampled_from([359.99, 359.994, 359.996, 0.0, -0.0]))
tilt = st.one_of(st.floats(-327.67, 327.67), st.just(-0.0))
rng = st.one_of(st.floats(0.01, 167772.15), st.sampled_from([655.35, 655.36, 700.0]), st.just(NAN))
frames = st.sampled_from(rdi_pd0.FRAMES)


@st.composite
def samples(draw: st.DrawFn, frame: str) -> DvlSample:
    n = draw(st.integers(0, 6))
    bt = draw(vec4)
    return DvlSample(
        t_ns=0,
        utc_ns=draw(utc_ns),
        ensemble=draw(st.one_of(st.integers(0, 2**24 - 1), st.sampled_from([65535, 65536, 65537, 2**24 - 1]))),
        bottom_valid=draw(st.booleans()),
        beam_ranges_m=draw(st.tuples(rng, rng, rng, rng)),
        bt_vel_beam=bt, bt_vel_instrument=bt, bt_vel_ship=bt, bt_vel_earth=bt,
        cell_frame=frame,
        cell_velocities=tuple(draw(vec4) for _ in range(n)),
        heading_deg=draw(heading),
        pitch_deg=draw(tilt),
        roll_deg=draw(tilt),
        depth_m=draw(st.floats(0.0, 6553.5)),
        temperature_c=draw(st.floats(-327.68, 327.67)),
        salinity_psu=float(draw(st.integers(0, 65535))),
        sound_speed_m_s=float(draw(st.integers(1, 65535))),
        pressure_dbar=draw(st.floats(-2_000_000.0, 2_000_000.0)),
        distance_made_good_earth_m=draw(st.tuples(*[st.floats(-2e8, 2e8) | st.just(NAN)] * 3)),
        altitude_m=draw(st.floats(0.0, 9999.0) | st.just(NAN)),
        time_since_bottom_s=draw(st.floats(0.0, 999.0) | st.just(NAN)),
    )


def close(got: float, want: float, quantum: float) -> bool:
    return abs(got - want) <= quantum / 2 + EPS * max(1.0, abs(want))


def heading_close(got: float, want: float) -> bool:
    d = (got - want) % 360.0
    return min(d, 360.0 - d) <= 0.005 + EPS * 360


def utc_parts(ns: int) -> tuple[int, ...]:
    import datetime as dt

    t = dt.datetime(1970, 1, 1) + dt.timedelta(microseconds=ns // 1000)
    return t.year, t.month, t.day, t.hour, t.minute, t.second, t.microsecond // 10000


@SETTINGS
@given(data=st.data(), frame=frames, variant=st.sampled_from(list(rdi_pd0.VARIANTS)), cells=st.integers(1, 5))
def test_pd0_round_trip(data: st.DataObject, frame: str, variant: str, cells: int) -> None:
    s = data.draw(samples(frame))
    o = rdi_pd0.Options(variant=variant, coord_frame=frame, cells=cells)
    raw = rdi_pd0.encode_pd0(s, o)
    e = rdi_pd0.decode(raw)
    assert rdi_pd0.encode_ensemble(e) == raw  # one table for both directions
    v, bt = e.variable, e.bottom_track
    assert v is not None and bt is not None
    assert v.ensemble == s.ensemble
    y, mo, d, h, mi, sec, cs = utc_parts(s.utc_ns)
    assert (v.rtc_year, v.rtc_month, v.rtc_day, v.rtc_hour, v.rtc_minute, v.rtc_second, v.rtc_hundredths) == (
        y % 100, mo, d, h, mi, sec, cs)
    if v.y2k_day is not None:
        assert v.year == y  # the century survives the 1999 -> 2000 and 2099 -> 2100 roll-overs
    assert heading_close(v.heading_deg, s.heading_deg) and 0 <= v.heading_deg < 360
    assert close(v.pitch_deg, s.pitch_deg, 0.01) and close(v.roll_deg, s.roll_deg, 0.01)
    assert close(v.depth_m, s.depth_m, 0.1) and close(v.temperature_c, s.temperature_c, 0.01)
    assert v.salinity_ppt == s.salinity_psu and v.sound_speed_m_s == s.sound_speed_m_s
    if v.pressure_dbar is not None:
        assert close(v.pressure_dbar, s.pressure_dbar, 0.001)
    # bottom track: the bottom's motion, i.e. the vehicle velocity negated; nan <-> -32768
    want = getattr(s, f"bt_vel_{frame}") if s.bottom_valid else (NAN,) * 4
    for got, w in zip(bt.velocity_m_s, want, strict=True):
        assert math.isnan(got) if math.isnan(w) else close(got, -w, 0.001)
    for got, r in zip(bt.range_m, s.beam_ranges_m, strict=True):
        if not s.bottom_valid or math.isnan(r):
            assert math.isnan(got)
        else:
            assert close(got, r, 0.01)
    assert e.velocity_m_s is not None and len(e.velocity_m_s) == cells
    padded = (tuple(s.cell_velocities) + ((NAN,) * 4,) * cells)[:cells]
    for cell_got, cell_want in zip(e.velocity_m_s, padded, strict=True):
        for got, w in zip(cell_got, cell_want, strict=True):
            assert math.isnan(got) if math.isnan(w) else close(got, w, 0.001)


@SETTINGS
@given(data=st.data(), frame=frames)
def test_pd45_round_trip(data: st.DataObject, frame: str) -> None:
    s = data.draw(samples(frame))
    o = rdi_pd45.Options(coord_frame=frame)
    for m in (rdi_pd45.decode(rdi_pd45.encode_pd4(s, o)), rdi_pd45.decode(rdi_pd45.encode_pd5(s, o))):
        assert m.coord_frame == frame
        want = getattr(s, f"bt_vel_{frame}") if s.bottom_valid else (NAN,) * 4
        for got, w in zip(m.velocity_m_s, want, strict=True):  # vehicle motion: not negated
            assert math.isnan(got) if math.isnan(w) else close(got, w, 0.001)
        for got, r in zip(m.range_m, s.beam_ranges_m, strict=True):
            if not s.bottom_valid or math.isnan(r):
                assert math.isnan(got)
            else:
                assert close(got, min(r, 655.35), 0.01)  # PD4 ranges are u16 cm: they saturate
        _, _, _, h, mi, sec, cs = utc_parts(s.utc_ns)
        assert (m.tofp_hour, m.tofp_minute, m.tofp_second, m.tofp_hundredths) == (h, mi, sec, cs)
        assert close(m.temperature_c, s.temperature_c, 0.01)
        if m.kind == "PD5":
            assert m.heading_deg is not None and heading_close(m.heading_deg, s.heading_deg)
            assert m.pitch_deg is not None and close(m.pitch_deg, s.pitch_deg, 0.01)
            assert m.depth_m is not None and close(m.depth_m, s.depth_m, 0.1)
            assert m.dmg_bottom_m is not None
            for got, w in zip(m.dmg_bottom_m[:3], s.distance_made_good_earth_m, strict=True):
                assert math.isnan(got) if math.isnan(w) else close(got, w, 0.1)


@SETTINGS
@given(data=st.data(), padding=st.sampled_from(["space", "zero"]))
def test_pd6_round_trip(data: st.DataObject, padding: str) -> None:
    s = data.draw(samples("earth"))
    s = DvlSample(**{**{f: getattr(s, f) for f in s.__slots__}, "water_valid": data.draw(st.booleans())})
    o = rdi_ascii.Options(padding=padding)
    burst = rdi_ascii.encode_pd6(s, o)
    parser = rdi_ascii.make_parser()
    lines = {m.kind: m for m in parser.feed(burst)}
    assert list(lines) == list(rdi_ascii.ORDER) and parser.stats.error_count == 0
    assert all(len(x) <= 82 for x in burst.split(b"\r\n"))
    sa = lines["SA"]
    assert heading_close(sa["heading_deg"], s.heading_deg) and close(sa["pitch_deg"], s.pitch_deg, 0.01)
    y, mo, d, h, mi, sec, cs = utc_parts(s.utc_ns)
    assert lines["TS"]["time"] == f"{y % 100:02d}{mo:02d}{d:02d}{h:02d}{mi:02d}{sec:02d}{cs:02d}"
    assert close(lines["TS"]["temperature_c"], s.temperature_c, 0.1)
    for kind, field in (("BI", "instrument"), ("BS", "ship"), ("BE", "earth")):
        m = lines[kind]
        want = getattr(s, f"bt_vel_{field}")
        k = 4 if kind == "BI" else 3
        ok = s.bottom_valid and not any(math.isnan(x) for x in want[:3])
        assert m.valid == ok
        for got, w in zip(list(m.values.values())[:k], want[:k], strict=True):
            if ok and not math.isnan(w):
                assert close(got, w * 1000, 1.0)  # mm/s, vehicle motion
            elif not ok:
                assert math.isnan(got)


def test_infinities_become_bad_values_not_errors() -> None:
    """No wire carries inf: every encoder writes the bad marker (or saturates) instead of raising."""
    inf = math.inf
    s = DvlSample(t_ns=0, utc_ns=0, ensemble=1, bottom_valid=True, beam_ranges_m=(inf, 1.0, -inf, 2.0),
                  bt_vel_earth=(inf, -inf, 1.0, 2.0), bt_vel_ship=(inf, 0.0, 0.0, 0.0),
                  cell_velocities=((inf, -inf, 0.0, 0.0),), heading_deg=inf, pitch_deg=-inf, temperature_c=inf,
                  pressure_dbar=inf, depth_m=inf, sound_speed_m_s=inf)
    e = rdi_pd0.decode(rdi_pd0.encode_pd0(s, rdi_pd0.Options(cells=2)))
    assert e.bottom_track is not None and math.isnan(e.bottom_track.range_m[0])
    assert e.bottom_track.range_m[1] == 1.0 and math.isnan(e.bottom_track.velocity_m_s[0])
    assert rdi_pd45.decode(rdi_pd45.encode_pd5(s, rdi_pd45.Options())).range_m[1] == 1.0
    lines = rdi_ascii.make_parser().feed(rdi_ascii.encode_pd6(s, rdi_ascii.Options()))
    assert len(lines) == 11 and not {m.kind: m for m in lines}["BS"].valid
