"""Instrument profiles: every shipped one loads; bad ones give exactly the expected one-line errors.

Also the registry (both codec-module shapes, lookup errors listing the known names), the runtime
stream (message order, every-Nth and own-rate schedules, polls) and ``hil-bridge profiles check``
run as a real process.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from hil_bridge.codecs.registry import CODEC_MODULES, Codec, CodecRegistry, default_registry
from hil_bridge.commands.emit import parse_duration
from hil_bridge.errors import ConfigError
from hil_bridge.instruments import (
    InstrumentProfileError,
    InstrumentStream,
    SerialLink,
    load_instrument,
    shipped_instrument_paths,
)
from sim_core.samples import AltimeterSample, GpsSample

REPO = Path(__file__).resolve().parents[3]

# a minimal valid profile over a codec that is always there (the altimeters module ships with issue 4)
GOOD = """
name = "test-alt"
manufacturer = "Tritech"
model = "PA500"
protocol = "tritech_pa500"
rate_hz = 2.0
[serial]
baud = 9600
framing = "8N1"
[[messages]]
name = "RANGE"
[sensor]
kind = "altimeter"
max_range_m = 50.0
"""


def _write(tmp_path: Path, text: str, name: str | None = None) -> Path:
    """The profile in a file named after it (``name``: another file name, to test that check)."""
    m = re.search(r'^\s*name\s*=\s*"([^"]*)"', text, re.MULTILINE)
    p = tmp_path / (name or f"{m.group(1) if m and m.group(1) else 'p'}.toml")
    p.write_text(textwrap.dedent(text))
    return p


def _errors(path: Path) -> list[str]:
    with pytest.raises(InstrumentProfileError) as info:
        load_instrument(path)
    # the message is the errors, one per line, and nothing else
    assert str(info.value).splitlines() == info.value.errors
    return info.value.errors


# ---------------------------------------------------------------- shipped profiles


def test_there_are_shipped_profiles_for_the_core_instruments() -> None:
    names = {p.stem for p in shipped_instrument_paths()}
    # the GPS pair, a PD0 DVL and an altimeter are the minimum every rig needs
    assert {"ublox-m8n", "garmin-gps16x", "rdi-explorer-pd0", "tritech-pa500"} <= names


@pytest.mark.parametrize("path", shipped_instrument_paths(), ids=lambda p: p.stem)
def test_every_shipped_profile_loads_and_validates(path: Path) -> None:
    prof = load_instrument(path)
    assert prof.name == path.stem, "the file name is the profile's name (how users refer to it)"
    codec = prof.codec()
    assert all(m.name in codec.encoders for m in prof.messages)
    assert prof.sensor_config is not None, "the [sensor] table must validate against sim_core's sensor config"
    if prof.polled:
        assert prof.poll_commands and codec.answer is not None


def test_load_by_name_equals_load_by_path() -> None:
    by_name = load_instrument("ublox-m8n")
    by_path = load_instrument(REPO / "device_profiles" / "instruments" / "ublox-m8n.toml")
    assert by_name.options == by_path.options and by_name.messages == by_path.messages


# ---------------------------------------------------------------- bad profiles


def test_good_profile_loads(tmp_path: Path) -> None:
    prof = load_instrument(_write(tmp_path, GOOD))
    assert prof.protocol == "tritech_pa500" and prof.rate_hz == 2.0 and not prof.polled
    assert isinstance(prof.link, SerialLink) and prof.link.baud == 9600
    assert prof.link.bits_per_byte == 10  # 8N1: start + 8 data + stop


def test_every_error_of_a_file_is_listed_one_line_each(tmp_path: Path) -> None:
    bad = GOOD.replace('name = "test-alt"', 'name = "Test Alt"').replace("baud = 9600", "baud = 9601")
    bad = bad.replace('framing = "8N1"', 'framing = "8X1"').replace("rate_hz = 2.0", "rate_hz = -1")
    bad = bad.replace('name = "RANGE"', 'name = "RANGE"\nevery = 0')
    path = _write(tmp_path, bad)
    src = str(path)
    assert _errors(path) == [
        f"{src}: name: expected a lower-case name of letters, digits, '.', '_' or '-', got 'Test Alt'",
        f"{src}: rate_hz: expected a number > 0 and <= 1000, got -1",
        f"{src}: messages[0].every: expected an integer >= 1 (every Nth sample), got 0",
        f"{src}: serial.baud: expected one of 1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, "
        "460800, 921600, got 9601",
        f"{src}: serial.framing: expected data bits, parity and stop bits like 8N1 or 7E1, got '8X1'",
    ]


def test_unknown_protocol_lists_the_known_ones(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD.replace('"tritech_pa500"', '"tritech_pa5000"'))
    (line,) = _errors(path)
    assert line.startswith(f"{path}: protocol: expected a known protocol (unknown protocol 'tritech_pa5000': known: ")
    assert "tritech_pa500" in line and "nmea0183" in line and line.endswith(", got 'tritech_pa5000'")


def test_unknown_message_and_codec_option_are_named(tmp_path: Path) -> None:
    text = GOOD.replace('name = "RANGE"', 'name = "RANG"') + '\n[options]\ndigits = "9P9"\n'
    path = _write(tmp_path, text)
    errs = _errors(path)
    assert errs[0] == (f"{path}: messages[0].name: expected a message of protocol tritech_pa500 (RANGE, PADBT), "
                       "got 'RANG'")
    # the codec's own options_from_dict names the file and the option; kept as it is
    assert errs[1].startswith(f"{path}: options.digits: expected one of ") and errs[1].endswith("got '9P9'")
    assert len(errs) == 2


def test_sensor_table_is_validated_against_the_sensor_model(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD.replace("max_range_m = 50.0", "max_rnage_m = 50.0"))
    (line,) = _errors(path)
    assert line == f"{path}: sensor.max_rnage_m: expected a known key (did you mean 'max_range_m'?), got 'max_rnage_m'"
    path = _write(tmp_path, GOOD.replace('kind = "altimeter"', 'kind = "sonar"'))
    (line,) = _errors(path)
    assert line == (f"{path}: sensor.kind: expected one of gps, compass, imu, pressure, ctd, altimeter, dvl, usbl, "
                     "multibeam, got 'sonar'")
    path = _write(tmp_path, GOOD + "rate_hz = 3.0\n")
    (line,) = _errors(path)
    assert line.startswith(f"{path}: sensor.rate_hz: expected no rate here")


def test_missing_fields_and_unknown_top_level_keys(tmp_path: Path) -> None:
    path = _write(tmp_path, 'name = "x"\nprotocl = "nmea0183"\n')
    errs = _errors(path)
    src = str(path)
    assert errs[0] == f"{src}: protocl: no such key; did you mean 'protocol'?"
    assert f"{src}: manufacturer: expected a non-empty string, got 'missing'" in errs
    assert f"{src}: protocol: expected a protocol name, got 'missing'" in errs
    assert f"{src}: rate_hz: expected a sample rate in Hz, got 'missing'" in errs
    assert f"{src}: messages: expected a non-empty array of [[messages]] tables, got 'missing'" in errs
    assert f"{src}: serial: expected exactly one of [serial], [can] or [network], got 'none'" in errs


def test_polled_mode_needs_poll_commands_and_a_polled_codec(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD.replace("rate_hz = 2.0", 'rate_hz = 2.0\nmode = "polled"'))
    assert _errors(path) == [f"{path}: poll.commands: expected the poll commands of a polled instrument, got 'missing'"]
    va = GOOD.replace('"tritech_pa500"', '"valeport_va500"').replace('"RANGE"', '"PRVAT"')
    va = va.replace("rate_hz = 2.0", 'rate_hz = 2.0\nmode = "polled"') + '[poll]\ncommands = ["Z"]\n'
    path = _write(tmp_path, va)
    assert _errors(path) == [f"{path}: poll: expected a protocol that answers polls (valeport_va500 does not)"]


def test_message_rate_above_the_instrument_rate_is_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD.replace('name = "RANGE"', 'name = "RANGE"\nrate_hz = 5.0'))
    assert _errors(path) == [f"{path}: messages[0].rate_hz: expected at most the instrument's rate_hz (2), got 5.0"]


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "name = \n")
    (line,) = _errors(path)
    assert line.startswith(f"{path}: not valid TOML: ")
    with pytest.raises(InstrumentProfileError, match="no such instrument profile"):
        load_instrument(tmp_path / "absent.toml")


# ---------------------------------------------------------------- registry


def test_registry_loads_every_codec_module_that_exists() -> None:
    reg = default_registry()
    assert not reg.broken, f"codec modules that failed to load: {reg.broken}"
    assert {"nmea0183", "rdi_pd0", "tritech_pa500", "valeport_va500", "benthos_psa916"} <= set(reg.names())
    # every module of the codecs package that declares a protocol is one the registry loads
    pkg = REPO / "hil_bridge" / "codecs"
    for py in pkg.glob("*.py"):
        text = py.read_text()
        if "\nPROTOCOL = " in text or "\nPROTOCOLS: " in text or "\nPROTOCOLS = " in text:
            assert f"hil_bridge.codecs.{py.stem}" in CODEC_MODULES, py.name


def test_registry_lookup_error_lists_known_names() -> None:
    reg = default_registry()
    with pytest.raises(ConfigError) as info:
        reg.get("nmea0813")
    msg = str(info.value)
    assert msg.startswith("unknown protocol 'nmea0813': known: ") and "\n" not in msg
    assert all(n in msg for n in reg.names())
    with pytest.raises(ConfigError, match="has no message 'XYZ': known: GGA"):
        reg.get("nmea0183").encoder("XYZ")


def test_registry_takes_both_module_shapes() -> None:
    def enc(sample: Any, options: Any) -> bytes:
        return b"x"

    single = SimpleNamespace(
        PROTOCOL="one", Options=dict, options_from_dict=lambda d, s: dict(d), ENCODERS={"M": enc},
        SAMPLE_TYPES={"M": GpsSample}, make_parser=lambda o=None: None, decode=lambda d, o=None: None,
    )
    multi = SimpleNamespace(PROTOCOLS={"two": single, "three": single})
    reg = CodecRegistry(modules=())
    reg.register(Codec.from_namespace("one", "m1", single))
    for name, ns in multi.PROTOCOLS.items():
        reg.register(Codec.from_namespace(name, "m2", ns))
    assert reg.names() == ["one", "three", "two"]
    assert reg.get("two").encoder("M")(None, None) == b"x" and reg.get("one").answer is None
    with pytest.raises(ValueError, match="registered twice"):
        reg.register(Codec.from_namespace("one", "m3", single))


def test_registry_reports_a_broken_module_instead_of_crashing() -> None:
    reg = CodecRegistry(modules=("hil_bridge.codecs.base", "hil_bridge.codecs.not_written_yet"))
    assert len(reg) == 0
    # base.py exists but is not a codec; a module that does not exist is simply absent
    assert set(reg.broken) == {"hil_bridge.codecs.base"}


# ---------------------------------------------------------------- runtime stream


def test_stream_orders_messages_and_honours_every_and_own_rate(tmp_path: Path) -> None:
    text = GOOD.replace('[[messages]]\nname = "RANGE"\n',
                        '[[messages]]\nname = "PADBT"\nrate_hz = 0.5\n[[messages]]\nname = "RANGE"\nevery = 2\n')
    prof = load_instrument(_write(tmp_path, text))
    stream = InstrumentStream(prof)
    sample = AltimeterSample(0, 12.345, True)
    sent: list[tuple[float, str]] = []
    for k in range(8):  # 4 s at 2 Hz
        t_ns = k * 500_000_000
        sent += [(em.t_ns / 1e9, em.message) for em in stream.on_sample(t_ns, {AltimeterSample: sample})]
    # PADBT every 2 s on its own schedule, listed first; RANGE on epochs 0, 2, 4, 6
    assert sent == [(0.0, "PADBT"), (0.0, "RANGE"), (1.0, "RANGE"), (2.0, "PADBT"), (2.0, "RANGE"), (3.0, "RANGE")]
    assert stream.messages_sent == 6


def test_polled_stream_answers_its_poll_only() -> None:
    prof = load_instrument("tritech-pa500-polled")
    stream = InstrumentStream(prof)
    samples: dict[type, Any] = {AltimeterSample: AltimeterSample(0, 7.25, True)}
    assert stream.on_sample(0, samples) == [], "a polled instrument says nothing unasked"
    assert stream.answer(b"Z", samples) == b"007.250m\r\n"
    assert stream.answer(b"Q", samples) is None


# ---------------------------------------------------------------- CLI


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil_bridge.cli", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=120)


def test_profiles_check_cli_passes_on_shipped_profiles() -> None:
    proc = _cli("profiles", "check")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip() == f"{len(shipped_instrument_paths())} profile(s) OK"
    listing = _cli("profiles", "list")
    assert listing.returncode == 0 and "ublox-m8n" in listing.stdout and "rdi_pd0" in listing.stdout


def test_profiles_check_cli_lists_every_error_and_exits_1(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = _write(tmp_path / "a", GOOD.replace("baud = 9600", "baud = 1"))
    b = _write(tmp_path / "b", GOOD.replace("rate_hz = 2.0", "rate_hz = 0").replace('"RANGE"', '"NOPE"'))
    proc = _cli("profiles", "check", str(a), str(b))
    assert proc.returncode == 1
    lines = proc.stdout.splitlines()
    assert len(lines) == 3 and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"{a}: serial.baud: expected one of ")
    assert lines[1] == f"{b}: rate_hz: expected a number > 0 and <= 1000, got 0"
    assert lines[2].startswith(f"{b}: messages[0].name: expected a message of protocol tritech_pa500")


@pytest.mark.parametrize(("text", "seconds"), [("60s", 60.0), ("10m", 600.0), ("2h", 7200.0), ("1h30m", 5400.0),
                                               ("1.5s", 1.5)])
def test_durations_parse(text: str, seconds: float) -> None:
    assert parse_duration(text) == seconds


@pytest.mark.parametrize("text", ["", "10 m", "2hours", "-5s", "0s", "1m1h", "s", "inf"])
def test_bad_durations_are_one_line_errors(text: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_duration(text)
    assert str(info.value).startswith("--duration: expected a duration") and "\n" not in str(info.value)


def test_emit_bad_duration_is_a_one_line_error_exit_2() -> None:
    proc = _cli("emit", "tritech-pa500", "--duration", "ten minutes")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == ("hil-bridge emit: --duration: expected a duration like 90s, 10m, 2h or 1h30m, "
                                   "got 'ten minutes'")


def test_emit_takes_a_path_and_names_an_unknown_profile_in_one_line(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    out = tmp_path / "x.bin"
    proc = _cli("emit", str(path), "--duration", "5s", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    lines = out.read_bytes().split(b"\r\n")
    assert len(lines) == 2 * 5 + 1 + 1 and lines[-1] == b"", "2 Hz for 5 s, both ends included"
    proc = _cli("emit", "no-such-altimeter")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "no such instrument profile (shipped: " in proc.stderr and "tritech-pa500" in proc.stderr


def test_a_stream_too_fast_for_its_baud_rate_is_rejected(tmp_path: Path) -> None:
    text = (REPO / "device_profiles" / "instruments" / "rdi-explorer-pd0.toml").read_text()
    text = text.replace("rate_hz = 1.0", "rate_hz = 2.0").replace("baud = 38400", "baud = 9600")
    path = _write(tmp_path, text)
    (line,) = _errors(path)
    # interfaces.md: "a PD0 stream with bottom track at 2 Hz needs at least 19200 baud"
    assert line.startswith(f"{path}: serial.baud: expected at least 19200 baud for this message set (about ")
    assert line.endswith(" B/s at 2 Hz), got 9600")


def test_profile_name_must_be_its_file_name(tmp_path: Path) -> None:
    """The README: a profile is found by its file name, so ``name`` must equal it; ``profiles check`` says so."""
    path = _write(tmp_path, GOOD, "renamed.toml")
    proc = _cli("profiles", "check", str(path))
    assert proc.returncode == 1
    name = re.search(r'^name = "([^"]+)"', textwrap.dedent(GOOD), re.MULTILINE)
    assert name is not None
    assert proc.stdout.splitlines() == [
        f"{path}: name: expected the file's name 'renamed' (a profile is found by its file name: rename one or "
        f"the other), got {name.group(1)!r}"]
