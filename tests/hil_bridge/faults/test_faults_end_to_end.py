"""End to end: `hil-bridge run loopback --faults` in lockstep (repeatable to the byte), with the loopback flight
computer (a separate process reading the ptys with the project's parsers) flying its mission through them.

Each fault must appear in the capture exactly inside its scripted window and nowhere else (faults.csv, the
damaged bytes in the .tap, the faulted samples), the flight computer must survive them all and react as a real
one would (it waits at the surface while GPS is denied, climbs early over the false bottom, counts the DVL's bad
checksums and flies on the good ensembles), every injection is an event in the summary, the capture and the
bag, and two runs with one seed inject identically. Cost: two 10-minute lockstep runs, about 25 s each here.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.cli import main
from hil_bridge.codecs.registry import default_registry
from hil_bridge.rig import load_rig
from hil_bridge.transports.tap import Direction, read_tap

SCRIPT = """
[[fault]]
at = "0s"
for = "2m"
on = "gps"
fault = "gps_denial"

[[fault]]
at = "3m"
for = "1m"
on = "altimeter"
fault = "altimeter_false_bottom"
range_m = 3.0

[[fault]]
at = "6m"
for = "1m"
on = "dvl"
fault = "bit_flips"
rate = 0.001
"""
WINDOWS = {"gps_denial": (0.0, 120.0), "altimeter_false_bottom": (180.0, 240.0), "bit_flips": (360.0, 420.0)}
NS = 1_000_000_000


def _fly(tmp_path: Path, tag: str, *extra: str) -> tuple[dict[str, Any], list[dict[str, str]], Path]:
    script = tmp_path / "faults.toml"
    script.write_text(SCRIPT)
    cap, summary = tmp_path / f"cap-{tag}", tmp_path / f"summary-{tag}.json"
    rc = main(["run", "loopback", "--lockstep", "--seed", "3", "--duration", "10m", "--faults", str(script),
               "--capture", str(cap), "--summary", str(summary), "--run-dir", str(tmp_path / f"run-{tag}"), *extra])
    s = json.loads(summary.read_text())
    assert rc == 0, s.get("error")
    return s, list(csv.DictReader((cap / "faults.csv").open())), cap


def _inside(t_s: float, fault: str) -> bool:
    a, b = WINDOWS[fault]
    return a <= t_s < b


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], list[dict[str, str]], Path, Path]:
    tmp = tmp_path_factory.mktemp("faults-e2e")
    s, rows, cap = _fly(tmp, "a")
    return s, rows, cap, tmp


def test_every_fault_lands_in_its_window_and_is_an_event(flown: tuple[dict[str, Any], list[dict[str, str]],
                                                                      Path, Path]) -> None:
    s, rows, _, _ = flown
    assert s.get("error") is None
    by = s["faults"]["by_fault"]
    assert by["gps_denial"] > 0 and by["bit_flips"] > 0 and by["altimeter_false_bottom"] > 0
    assert sum(by.values()) == s["faults"]["injected"] == len([r for r in rows if r["event"] == "inject"])
    assert {r["fault"] for r in rows} == set(WINDOWS)
    for r in rows:
        assert _inside(float(r["t_s"]), r["fault"]), r
    for w in s["faults"]["windows"]:  # the summary's first and last injection, inside the window too
        assert _inside(w["first_s"], w["fault"]) and _inside(w["last_s"], w["fault"])


def test_the_capture_holds_the_damage_only_inside_the_windows(flown: tuple[dict[str, Any], list[dict[str, str]],
                                                                           Path, Path]) -> None:
    s, rows, cap, _ = flown
    # the DVL's .tap: the ensembles that fail their checksum (read back with the project's PD0 parser) are
    # exactly the ones bit_flips damaged, all inside its window
    spec = next(i for i in load_rig("loopback").instruments if i.name == "dvl")
    codec = default_registry().get(spec.profile.protocol)
    parser = codec.make_parser(codec.options_from_dict(dict(spec.profile.raw_options), "dvl"))
    bad = []
    for rec in read_tap(cap / "dvl.tap"):
        if rec.direction is Direction.SENT:
            before = parser.stats.error_count
            list(parser.feed(rec.payload))  # type: ignore[arg-type]
            if parser.stats.error_count > before:
                bad.append(rec.t_sim_ns / NS)
    flips = [float(r["t_s"]) for r in rows if r["fault"] == "bit_flips"]
    assert bad and len(bad) == len(flips) and all(_inside(t, "bit_flips") for t in bad)
    # and the flight computer, reading the pty with the same parser, counted the same errors (a flipped length
    # byte costs a resynchronisation: several errors for one ensemble)
    assert parser.stats.error_count == s["streams"]["dvl"]["decode_errors"]
    # the faulted samples: the altimeter reads the false bottom's 3.0 m exactly in its window, the GPS has no fix
    # all through its window
    alt = list(csv.DictReader((cap / "samples_altimeter.csv").open()))
    false = [float(r["deliver_t_s"]) for r in alt if float(r["range_m"]) == 3.0]
    assert false and all(_inside(t, "altimeter_false_bottom") for t in false)
    assert all(float(r["range_m"]) == 3.0 for r in alt if _inside(float(r["deliver_t_s"]), "altimeter_false_bottom"))
    # (outside its window the receiver has no fix only under water, or before its first fix)
    gps = list(csv.DictReader((cap / "samples_gps.csv").open()))
    denied = [r for r in gps if _inside(float(r["deliver_t_s"]), "gps_denial")]
    assert denied and all(int(float(r["fix_quality"])) == 0 for r in denied)
    assert any(int(float(r["fix_quality"])) > 0 for r in gps if float(r["deliver_t_s"]) >= WINDOWS["gps_denial"][1])


def test_the_flight_computer_survives_and_reacts(flown: tuple[dict[str, Any], list[dict[str, str]],
                                                              Path, Path]) -> None:
    s, _, cap, _ = flown
    m = s["mission"]
    # GPS denied at the surface: it waits for its fixes (no dive command before the fixes come back) ...
    acts = list(csv.DictReader((cap / "actuators.csv").open()))
    first_dive = min(float(r["t_s"]) for r in acts if float(r["cmd_pump_cc"]) < 0)
    assert first_dive > WINDOWS["gps_denial"][1]
    assert m["gps_timeouts"] == 0 and m["gps_fixes"] >= 5  # ... within its timeout, then it has them all
    # the false bottom: it climbs early (above its dive depth), inside the window
    assert m["early_climbs"] >= 1 and all(_inside(t, "altimeter_false_bottom") for t in m["early_climbs_t_s"])
    # the bad checksums: counted on the DVL's port only, the good ensembles still decoded
    st = s["streams"]
    assert st["dvl"]["decode_errors"] >= s["faults"]["by_fault"]["bit_flips"]
    dvl = list(csv.DictReader((cap / "samples_dvl.csv").open()))
    in_window = sum(_inside(float(r["deliver_t_s"]), "bit_flips") for r in dvl)
    lost = st["dvl"]["messages"] - st["dvl"]["messages_decoded"]
    assert 0 < lost <= in_window  # every ensemble outside the window decoded (none lost to a resynchronisation)
    assert all(v["decode_errors"] == 0 for k, v in st.items() if k != "dvl")
    # every byte the bridge wrote was read by the flight computer
    assert all(v["bytes_read"] == v["bytes"] for v in st.values())


def test_one_seed_injects_identically_and_the_bag_has_every_fault(
        flown: tuple[dict[str, Any], list[dict[str, str]], Path, Path]) -> None:
    pytest.importorskip("rosbags", reason="rosbags (the [record] extra) reads the bag back")
    from rosbags.highlevel import AnyReader

    _, rows, _, tmp = flown
    bag = tmp / "bag"
    _, rows2, _ = _fly(tmp, "b", "--record", str(bag))
    assert rows2 == rows  # one seed, one injection (recording changes nothing)
    with AnyReader([bag]) as rd:
        events = [rd.deserialize(raw, con.msgtype) for con, _, raw in rd.messages()
                  if con.topic == "/events"]
    faults = [e.text for e in events if e.kind == "fault"]
    assert len(faults) == len(rows)
    assert sum(" inject:" in t for t in faults) == len([r for r in rows if r["event"] == "inject"])
