"""The fault script format (one-line errors), ``hil-bridge faults list/check``, and the run peer that
installs the hooks: driven here with a RunContext built by hand (the run loop is not involved)."""

from __future__ import annotations

import csv
from datetime import UTC, datetime
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bridge.cli import main
from hil_bridge.errors import ConfigError
from hil_bridge.faults import FAULTS, load_fault_script
from hil_bridge.faults.peer import FaultPeer, make_peers
from hil_bridge.rig import load_rig
from hil_bridge.run.options import RunOptions
from hil_bridge.run.peer import Delivered, RunContext
from hil_bridge.run.registry import RunSpec
from hil_bridge.timing import Mode
from sim_core.environment.geodesy import LocalFrame
from sim_core.samples import PressureSample

from .conftest import NS, PtyPair, SimClock

SCRIPT = """
description = "a GPS outage at the surface, a noisy DVL line"
repeat = "1h"

[[fault]]
at = "0s"
for = "2m"
on = "gps"
fault = "gps_denial"

[[fault]]
at = "10s"
for = "5s"
on = "pressure"
fault = "pressure_offset"
offset_dbar = 3.0

[[fault]]
at = "1m30s"
for = "30s"
on = "dvl"
fault = "bit_flips"
rate = 0.001
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "faults.toml"
    p.write_text(text)
    return p


def _refused(tmp_path: Path, text: str) -> str:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        load_fault_script(p)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{p}: ")
    return msg.removeprefix(f"{p}: ")


def test_script_loads_with_defaults_and_repeat(tmp_path: Path) -> None:
    s = load_fault_script(_write(tmp_path, SCRIPT))
    assert s.repeat_s == 3600.0
    assert [(f.at_s, f.for_s, f.on, f.fault) for f in s.faults] == [
        (0.0, 120.0, "gps", "gps_denial"), (10.0, 5.0, "pressure", "pressure_offset"), (90.0, 30.0, "dvl", "bit_flips")]
    assert s.faults[2].params == {"rate": 0.001}
    assert s.windows(s.faults[1], 0.0, 7300.0) == [(10.0, 15.0), (3610.0, 3615.0), (7210.0, 7215.0)]


ROW = '[[fault]]\nat = "1m"\nfor = "1m"\non = "gps"\n'


@pytest.mark.parametrize(("text", "message"), [
    (ROW + 'fault = "gps_denail"\n', "fault[0].fault: 'gps_denail': no such fault; did you mean 'gps_denial'?"),
    (ROW + 'fault = "bit_flips"\nrat = 0.1\n',
     "fault[0].rat: no such key; did you mean 'rate'? (bit_flips takes rate)"),
    (ROW + 'fault = "bit_flips"\nrate = 2.0\n', "fault[0].rate: expected a number in [0, 0.5], got 2.0"),
    (ROW + 'fault = "bit_flips"\nrate = "high"\n', "fault[0].rate: expected a number, got 'high'"),
    (ROW + 'fault = "link_drop"\ndirection = "up"\n',
     "fault[0].direction: expected one of commands, acks, both, got 'up'"),
    ('[[fault]]\nat = "-1m"\nfor = "1m"\non = "gps"\nfault = "dropout"\n',
     "fault[0].at: expected a duration >= 0 (90s, 10m, 2h or 1h30m), got '-1m'"),
    ('[[fault]]\nat = "1m"\non = "gps"\nfault = "dropout"\n',
     "fault[0].for: missing (every fault has at, for, on and fault)"),
    ('repeat = "1m"\n' + ROW + 'fault = "dropout"\n',
     "fault[0]: ends at 120 s, after the repeat period (60 s)"),
    ('repaet = "1h"\n', "repaet: no such key; did you mean 'repeat'?"),
])
def test_bad_scripts_are_one_line_errors(text: str, message: str, tmp_path: Path) -> None:
    assert _refused(tmp_path, text) == message


def test_targets_are_checked_against_the_rig(tmp_path: Path) -> None:
    from hil_bridge.faults.peer import rig_ports

    ports = rig_ports(load_rig("loopback"))
    for text, message in [
        (ROW.replace("gps", "gsp") + 'fault = "dropout"\n', "fault[0].on: 'gsp': no such port; did you mean 'gps'?"),
        (ROW + 'fault = "dvl_bottom_loss"\n', "fault[0].fault: dvl_bottom_loss applies to a dvl instrument; 'gps' is "
                                              "a gps"),
        (ROW + 'fault = "link_drop"\n', "fault[0].fault: link_drop is a link fault: on the flight computer's port, "
                                        "not 'gps'"),
        (ROW + 'fault = "can_bus_off"\n', "fault[0].fault: can_bus_off needs a can port; 'gps' carries bytes"),
    ]:
        s = load_fault_script(_write(tmp_path, text))
        with pytest.raises(ConfigError) as ei:
            s.check_targets(ports)
        assert str(ei.value) == f"{tmp_path / 'faults.toml'}: {message}"


def test_faults_list_documents_every_fault(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["faults", "list"]) == 0
    out = capsys.readouterr().out
    for name, kind in FAULTS.items():
        assert f"\n{name} ({kind.level} level" in out
        for p in kind.params:
            assert f"    {p} = " in out
    assert max(len(line) for line in out.splitlines()) <= 100


def test_faults_check_against_a_rig(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(tmp_path, SCRIPT)
    assert main(["faults", "check", str(p), "--rig", "loopback"]) == 0
    assert capsys.readouterr().out.strip() == f"{p}: 3 fault(s) OK, repeating every 3600 s"
    bad = _write(tmp_path, ROW.replace("gps", "dvl") + 'fault = "bias"\nfield = "depht_m"\n')
    assert main(["faults", "check", str(bad), "--rig", "loopback"]) == 2
    assert "fault[0].field: expected a number field of a dvl sample" in capsys.readouterr().err


def _ctx(tmp_path: Path, clock: SimClock) -> RunContext:
    return RunContext(mode=Mode.MAX, speed=1.0, period_ns=4 * NS, frame=LocalFrame(47.5, -53.0),
                      start_utc=datetime(2024, 6, 1, 12, tzinfo=UTC), t0_ns=0, run_dir=tmp_path, seed=11,
                      rig_name="loopback", sim_clock=clock)


def test_the_peer_installs_its_hooks_and_reports_every_injection(tmp_path: Path) -> None:
    script = _write(tmp_path, SCRIPT.replace('on = "dvl"', 'on = "dvl"').replace("rate = 0.001", "rate = 0.05"))
    cap = tmp_path / "capture"
    spec = RunSpec(load_rig("loopback"), RunOptions(mode=Mode.MAX, capture_dir=cap), {"faults": str(script)})
    peers = make_peers(spec)
    assert len(peers) == 1 and isinstance(peers[0], FaultPeer)
    peer = peers[0]
    clock = SimClock()
    ctx = _ctx(tmp_path, clock)
    peer.open(ctx)
    assert len(ctx.sample_hooks) == 1 and len(ctx.transport_hooks) == 1
    # the DVL's port, opened through the hooks as the loop opens it, is a real pty read through its symlink
    port = ctx.open_port("dvl", "pty://ttyDVL")
    pair = PtyPair.__new__(PtyPair)
    pair.transport = port  # type: ignore[assignment]
    pair.link, pair.fd = tmp_path / "ttyDVL", -1
    port.set_pacing(None)
    pair.reopen()
    got = b""
    try:
        for i in range(200):
            clock.at(float(i))
            before = port.stats.bytes_out
            port.send(b"\x7f\x7f" + bytes(range(40)))
            got += pair.read_exact(port.stats.bytes_out - before)  # read as it comes: no backlog drops
            d = ctx.sample_hooks[0](Delivered(i * NS, "glider", "pressure", PressureSample(i * NS, 20.0, 19.8)))
            assert d is not None
            assert d.sample.pressure_dbar == (23.0 if 10 <= i < 15 else 20.0)
    finally:
        if pair.fd >= 0:
            import os

            os.close(pair.fd)
        port.close()
    k = 42
    damaged = {i for i in range(200) if got[i * k:(i + 1) * k] != b"\x7f\x7f" + bytes(range(40))}
    assert damaged and damaged <= set(range(90, 120))
    peer.on_end(200 * NS, "end")
    summary = peer.summary()["faults"]
    assert summary["by_fault"]["pressure_offset"] == 5
    assert summary["by_fault"]["bit_flips"] == len(damaged)
    assert summary["by_fault"]["gps_denial"] == 0  # no GPS samples went through in this test
    rows = list(csv.DictReader((cap / "faults.csv").open()))
    assert len(rows) == summary["injected"]
    assert {r["fault"] for r in rows} == {"pressure_offset", "bit_flips"}
    assert all(90 <= float(r["t_s"]) < 120 for r in rows if r["fault"] == "bit_flips")
    peer.close()


def test_no_faults_no_peer() -> None:
    spec = RunSpec(load_rig("loopback"), RunOptions(mode=Mode.MAX), {})
    assert make_peers(spec) == []


_values = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True),
                    st.text(max_size=12), st.lists(st.integers(), max_size=3))
_keys = st.sampled_from(["at", "for", "on", "fault", "rate", "prob", "direction", "field", "step", "range_m",
                         "jump_s", "x", "gap_s"])


@settings(max_examples=400, deadline=None)
@given(rows=st.one_of(_values, st.lists(st.one_of(
    _values, st.dictionaries(_keys, st.one_of(_values, st.sampled_from(sorted(FAULTS))))), max_size=4)))
def test_any_table_is_accepted_or_refused_in_one_line(rows: object) -> None:
    """Whatever TOML gives the parser, the answer is fault specs or one ConfigError line, never a crash."""
    from hil_bridge.faults.script import parse_fault_tables

    try:
        specs = parse_fault_tables(rows, "fuzz.toml")
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("fuzz.toml: ")
        return
    for f in specs:
        assert f.fault in FAULTS and f.for_s > 0 and f.at_s >= 0 and set(f.params) <= set(FAULTS[f.fault].params)
