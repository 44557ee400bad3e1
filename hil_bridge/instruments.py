"""Instrument profiles (``device_profiles/instruments/<model>.toml``) and the stream each instrument sends.

A profile says which protocol an instrument model speaks and how: the message set (each message
every Nth sample or at its own rate), the sample rate, free-running or polled (and its poll commands),
the link (serial baud and framing, or CAN, or a network port), the codec options (validated by the
codec's own ``options_from_dict``) and a ``[sensor]`` table for the sensor model behind it.

Loading validates everything and collects every error of a file before raising, one line each:
``<file>: <field>: expected <what>, got <what was found>``.

:class:`InstrumentStream` is the runtime piece: given the samples of one instrument epoch it returns
the messages due, encoded, in the profile's order; given a poll request it returns the reply.

Example profile::

    name = "ublox-m8n"
    manufacturer = "u-blox"
    model = "NEO-M8N"
    protocol = "nmea0183"
    rate_hz = 1.0
    mode = "free-running"
    [serial]
    baud = 9600
    framing = "8N1"
    [[messages]]
    name = "GGA"
    [[messages]]
    name = "GSA"
    every = 5
    [options]
    talker = "GN"
    [sensor]
    kind = "gps"
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from hil_bridge.codecs.registry import Codec, CodecRegistry, default_registry
from hil_bridge.errors import ConfigError
from hil_bridge.paths import PROFILES_DIR, resolve_profile

__all__ = [
    "BAUD_RATES",
    "SENSOR_CONFIGS",
    "SENSOR_KINDS",
    "CanLink",
    "Emitted",
    "InstrumentProfile",
    "InstrumentProfileError",
    "InstrumentStream",
    "MessageSpec",
    "NetworkLink",
    "SerialLink",
    "load_instrument",
    "profile_from_dict",
    "sensor_config_class",
    "shipped_instrument_paths",
    "stream_bytes_per_s",
]

BAUD_RATES = (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
CAN_BITRATES = (125_000, 250_000, 500_000, 1_000_000)
_FRAMING = re.compile(r"^[5-8][NEOMS](1|1\.5|2)$")
_NAME = re.compile(r"^[a-z0-9][a-z0-9._-]*$")
# issue 13: + "multibeam" (sim_core/sensors/multibeam.py)
SENSOR_KINDS = ("gps", "compass", "imu", "pressure", "ctd", "altimeter", "dvl", "usbl", "multibeam")
"""What a ``[sensor] kind`` may name: the sensor models of :mod:`sim_core` (one per sample type)."""

_TOP_KEYS = {
    "name", "manufacturer", "model", "description", "protocol", "rate_hz", "mode", "messages",
    "serial", "can", "network", "options", "sensor", "poll",
}


class InstrumentProfileError(ConfigError):
    """Every error found in one profile file; ``errors`` holds them, one line each."""

    def __init__(self, errors: Sequence[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


@dataclass(frozen=True)
class MessageSpec:
    """One message of the set: emitted every ``every``-th sample, or at its own ``rate_hz``."""

    name: str
    every: int = 1
    rate_hz: float | None = None


@dataclass(frozen=True)
class SerialLink:
    baud: int
    framing: str = "8N1"

    @property
    def bits_per_byte(self) -> float:
        """Start bit + data bits + parity + stop bits (what one byte costs on the wire)."""
        data, parity, stop = int(self.framing[0]), self.framing[1], float(self.framing[2:])
        return 1 + data + (0 if parity == "N" else 1) + stop

    @property
    def bytes_per_s(self) -> float:
        return self.baud / self.bits_per_byte


@dataclass(frozen=True)
class CanLink:
    bitrate: int = 250_000


@dataclass(frozen=True)
class NetworkLink:
    transport: str
    port: int


@dataclass(frozen=True)
class InstrumentProfile:
    """A validated instrument profile (see the module docstring for the file layout)."""

    source: str
    name: str
    manufacturer: str
    model: str
    protocol: str
    rate_hz: float
    polled: bool
    messages: tuple[MessageSpec, ...]
    link: SerialLink | CanLink | NetworkLink
    options: Any
    sensor: Mapping[str, Any]
    poll_commands: tuple[bytes, ...] = ()
    description: str = ""
    sensor_config: Any = None
    """The sensor model's config object when :mod:`sim_core` defines one for ``sensor.kind``, else None."""
    raw_options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def sensor_kind(self) -> str:
        return str(self.sensor.get("kind", ""))

    @property
    def is_can(self) -> bool:
        return isinstance(self.link, CanLink)

    def codec(self, registry: CodecRegistry | None = None) -> Codec:
        return (registry or default_registry()).get(self.protocol)


def shipped_instrument_paths() -> list[Path]:
    """Every instrument profile shipped under ``device_profiles/instruments/``, sorted."""
    return sorted((PROFILES_DIR / "instruments").glob("*.toml"))


# ---------------------------------------------------------------- validation helpers


class _Errors:
    """Collects one-line errors for one file."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []

    def add(self, fld: str, expected: str, got: object = None) -> None:
        msg = f"{self.source}: {fld}: expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        self.lines.append(msg)

    def add_line(self, line: str) -> None:
        # codec and sensor validators already name the file; keep their line as it is
        self.lines.append(line if line.startswith(self.source) else f"{self.source}: {line}")


def _is_num(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _str(d: Mapping[str, Any], key: str, err: _Errors, *, required: bool = True, pattern: re.Pattern[str] | None = None,
         what: str = "a non-empty string") -> str:
    v = d.get(key)
    if v is None:
        if required:
            err.add(key, what, "missing")
        return ""
    if not isinstance(v, str) or not v or (pattern is not None and not pattern.match(v)):
        err.add(key, what, v)
        return ""
    return v


def _pos(v: object, fld: str, err: _Errors, *, upper: float = 1e6) -> float | None:
    if not _is_num(v) or not math.isfinite(float(v)) or not 0 < float(v) <= upper:  # type: ignore[arg-type]
        err.add(fld, f"a number > 0 and <= {upper:g}", v)
        return None
    return float(v)  # type: ignore[arg-type]


SENSOR_CONFIGS: Mapping[str, tuple[str, str]] = {
    "gps": ("sim_core.sensors.gps", "GpsConfig"),
    "compass": ("sim_core.sensors.inertial", "CompassConfig"),
    "imu": ("sim_core.sensors.inertial", "ImuConfig"),
    "pressure": ("sim_core.sensors.pressure", "PressureConfig"),
    "ctd": ("sim_core.sensors.ctd", "CtdConfig"),
    "altimeter": ("sim_core.sensors.altimeter", "AltimeterConfig"),
    "dvl": ("sim_core.sensors.dvl", "DvlConfig"),
    "usbl": ("sim_core.sensors.usbl", "UsblConfig"),
    "multibeam": ("sim_core.sensors.multibeam", "MultibeamConfig"),  # issue 13: swath sonar
}
"""Sensor kind to the sensor model's config dataclass (module, class) in :mod:`sim_core.sensors`."""


def sensor_config_class(kind: str) -> Any:
    """The config dataclass of the sensor model ``kind``, or None when :mod:`sim_core` has none (yet)."""
    import importlib

    modname, clsname = SENSOR_CONFIGS[kind]
    try:
        mod = importlib.import_module(modname)
    except ImportError:
        return None
    return getattr(mod, clsname, None)


def _sensor_config(kind: str, table: Mapping[str, Any], rate_hz: float | None, err: _Errors) -> Any:
    """Validate ``[sensor]`` against the sensor model's config dataclass (``from_dict``), when it exists.

    The instrument's ``rate_hz`` is the sensor's sample rate, so it is given once, at the top of the
    profile, and passed to the config here. Without a config class the table is checked for plain values.
    """
    body = {k: v for k, v in table.items() if k != "kind"}
    if "rate_hz" in body:
        err.add("sensor.rate_hz", "no rate here: the profile's top-level rate_hz is the sensor's rate", body["rate_hz"])
        body.pop("rate_hz")
    for k, v in body.items():
        ok = _is_num(v) or isinstance(v, str | bool) or (isinstance(v, list) and all(_is_num(x) for x in v))
        if not ok:
            err.add(f"sensor.{k}", "a number, string, boolean or list of numbers", v)
    cls = sensor_config_class(kind)
    if cls is None:
        return None
    from sim_core.errors import SimCoreError

    if rate_hz is not None:
        body["rate_hz"] = rate_hz
    try:
        return cls.from_dict(body, err.source)
    except (SimCoreError, ConfigError, ValueError, TypeError) as exc:
        for line in str(exc).splitlines():
            err.add_line(line)
        return None


# ---------------------------------------------------------------- loading


def load_instrument(name_or_path: str | Path, registry: CodecRegistry | None = None) -> InstrumentProfile:
    """Load and validate one instrument profile by name (``ublox-m8n``) or path.

    Raises :class:`InstrumentProfileError` listing every error of the file, one line each.
    """
    path = resolve_profile(name_or_path, "instruments")
    source = str(path)
    if not path.is_file():
        known = ", ".join(p.stem for p in shipped_instrument_paths())
        raise InstrumentProfileError([f"{source}: no such instrument profile (shipped: {known})"])
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InstrumentProfileError([f"{source}: not valid TOML: {exc}"]) from None
    return profile_from_dict(data, source, registry)


def profile_from_dict(data: Mapping[str, Any], source: str, registry: CodecRegistry | None = None) -> InstrumentProfile:
    """Validate a parsed profile table (see :func:`load_instrument`)."""
    reg = registry or default_registry()
    err = _Errors(source)
    for key in sorted(set(data) - _TOP_KEYS):
        err.add(key, f"no such field (known: {', '.join(sorted(_TOP_KEYS))})", None)

    name = _str(data, "name", err, pattern=_NAME, what="a lower-case name of letters, digits, '.', '_' or '-'")
    manufacturer = _str(data, "manufacturer", err)
    model = _str(data, "model", err)
    description = _str(data, "description", err, required=False)

    protocol = _str(data, "protocol", err, what="a protocol name")
    codec: Codec | None = None
    if protocol:
        try:
            codec = reg.get(protocol)
        except ConfigError as exc:
            err.add("protocol", f"a known protocol ({exc})", protocol)

    rate = data.get("rate_hz")
    rate_hz = _pos(rate, "rate_hz", err, upper=1000.0) if rate is not None else None
    if rate is None:
        err.add("rate_hz", "a sample rate in Hz", "missing")

    mode = data.get("mode", "free-running")
    if mode not in ("free-running", "polled"):
        err.add("mode", "'free-running' or 'polled'", mode)
    polled = mode == "polled"

    messages = _messages(data.get("messages"), codec, rate_hz, err)
    link = _link(data, codec, err)
    options, raw_options = _options(data.get("options", {}), codec, source, err)
    poll_commands = _poll(data.get("poll"), polled, codec, err)

    sensor = data.get("sensor")
    sensor_cfg = None
    if not isinstance(sensor, dict):
        kinds = ", ".join(SENSOR_KINDS)
        err.add("sensor", f"a [sensor] table with kind = one of {kinds}", sensor if sensor is not None else "missing")
        sensor = {}
    else:
        kind = sensor.get("kind")
        if kind not in SENSOR_KINDS:
            err.add("sensor.kind", "one of " + ", ".join(SENSOR_KINDS), kind if kind is not None else "missing")
        else:
            sensor_cfg = _sensor_config(kind, sensor, rate_hz, err)

    if err.lines:
        raise InstrumentProfileError(err.lines)
    assert rate_hz is not None and link is not None  # guaranteed by the checks above
    prof = InstrumentProfile(
        source=source, name=name, manufacturer=manufacturer, model=model, protocol=protocol,
        rate_hz=rate_hz, polled=polled, messages=messages, link=link, options=options,
        sensor=dict(sensor), poll_commands=poll_commands, description=description,
        sensor_config=sensor_cfg, raw_options=raw_options,
    )
    if isinstance(link, SerialLink) and not polled:
        need = stream_bytes_per_s(prof, reg)
        if need > 0.9 * link.bytes_per_s:
            # 10 % spare: a stream that fills its line to the last bit drifts behind on any jitter
            fit = next((b for b in BAUD_RATES if 0.9 * SerialLink(b, link.framing).bytes_per_s >= need), None)
            want = f"at least {fit} baud" if fit else "a faster link"
            err.add("serial.baud", f"{want} for this message set (about {need:.0f} B/s at {rate_hz:g} Hz)", link.baud)
            raise InstrumentProfileError(err.lines)
    return prof


def stream_bytes_per_s(profile: InstrumentProfile, registry: CodecRegistry | None = None) -> float:
    """The instrument's average output (bytes per second) for representative samples of the canned dive."""
    codec = profile.codec(registry)
    samples = _samples()
    total = 0.0
    for m in profile.messages:
        sample = samples.get(codec.sample_types[m.name])
        if sample is None:
            continue
        data = codec.encoders[m.name](sample, profile.options)
        size = len(data) if isinstance(data, bytes | bytearray) else 0
        per_s = m.rate_hz if m.rate_hz is not None else profile.rate_hz / m.every
        total += size * per_s
    return total


@cache
def _samples() -> dict[type, Any]:
    from hil_bridge.canned_dive import example_samples

    return example_samples()


def _messages(v: object, codec: Codec | None, rate_hz: float | None, err: _Errors) -> tuple[MessageSpec, ...]:
    if not isinstance(v, list) or not v:
        err.add("messages", "a non-empty array of [[messages]] tables", v if v is not None else "missing")
        return ()
    out: list[MessageSpec] = []
    seen: set[str] = set()
    for i, m in enumerate(v):
        where = f"messages[{i}]"
        if not isinstance(m, dict):
            err.add(where, "a table with name and optionally every or rate_hz", m)
            continue
        for key in sorted(set(m) - {"name", "every", "rate_hz"}):
            err.add(f"{where}.{key}", "no such field (known: every, name, rate_hz)", None)
        name = m.get("name")
        if not isinstance(name, str) or not name:
            err.add(f"{where}.name", "a message name", name if name is not None else "missing")
            continue
        if codec is not None and name not in codec.encoders:
            err.add(f"{where}.name", f"a message of protocol {codec.name} ({', '.join(codec.encoders)})", name)
        if name in seen:
            err.add(f"{where}.name", "each message listed once", name)
        seen.add(name)
        every = m.get("every", 1)
        msg_rate = m.get("rate_hz")
        if "every" in m and msg_rate is not None:
            err.add(where, "either every or rate_hz, not both", None)
            continue
        if not isinstance(every, int) or isinstance(every, bool) or every < 1:
            err.add(f"{where}.every", "an integer >= 1 (every Nth sample)", every)
            every = 1
        r: float | None = None
        if msg_rate is not None:
            r = _pos(msg_rate, f"{where}.rate_hz", err, upper=1000.0)
            if r is not None and rate_hz is not None and r > rate_hz:
                err.add(f"{where}.rate_hz", f"at most the instrument's rate_hz ({rate_hz:g})", msg_rate)
        out.append(MessageSpec(name, every, r))
    return tuple(out)


def _link(data: Mapping[str, Any], codec: Codec | None, err: _Errors) -> SerialLink | CanLink | NetworkLink | None:
    present = [k for k in ("serial", "can", "network") if k in data]
    if len(present) != 1:
        err.add("serial", "exactly one of [serial], [can] or [network]", present or "none")
        return None
    kind = present[0]
    t = data[kind]
    if not isinstance(t, dict):
        err.add(kind, "a table", t)
        return None
    if kind == "serial":
        for key in sorted(set(t) - {"baud", "framing"}):
            err.add(f"serial.{key}", "no such field (known: baud, framing)", None)
        baud = t.get("baud")
        if baud not in BAUD_RATES or isinstance(baud, bool):
            err.add("serial.baud", "one of " + ", ".join(map(str, BAUD_RATES)), baud if baud is not None else "missing")
            baud = 9600
        framing = t.get("framing", "8N1")
        if not isinstance(framing, str) or not _FRAMING.match(framing):
            err.add("serial.framing", "data bits, parity and stop bits like 8N1 or 7E1", framing)
            framing = "8N1"
        return SerialLink(int(baud), framing)
    if kind == "can":
        for key in sorted(set(t) - {"bitrate"}):
            err.add(f"can.{key}", "no such field (known: bitrate)", None)
        bitrate = t.get("bitrate", 250_000)
        if bitrate not in CAN_BITRATES or isinstance(bitrate, bool):
            err.add("can.bitrate", "one of " + ", ".join(map(str, CAN_BITRATES)), bitrate)
            bitrate = 250_000
        if codec is not None and codec.name != "nmea2000":
            err.add("can", f"a [serial] or [network] link for protocol {codec.name}", "can")
        return CanLink(int(bitrate))
    for key in sorted(set(t) - {"transport", "port"}):
        err.add(f"network.{key}", "no such field (known: port, transport)", None)
    transport = t.get("transport")
    if transport not in ("tcp", "udp"):
        err.add("network.transport", "'tcp' or 'udp'", transport)
        transport = "tcp"
    port = t.get("port")
    if not isinstance(port, int) or isinstance(port, bool) or not 1 <= port <= 65535:
        err.add("network.port", "a port number 1-65535", port)
        port = 1
    return NetworkLink(str(transport), port)


def _options(v: object, codec: Codec | None, source: str, err: _Errors) -> tuple[Any, dict[str, Any]]:
    if not isinstance(v, dict):
        err.add("options", "a table of codec options", v)
        return None, {}
    if codec is None:
        return None, dict(v)
    try:
        return codec.options_from_dict(v, source), dict(v)
    except ConfigError as exc:
        for line in str(exc).splitlines():
            err.add_line(line)
        return None, dict(v)


def _poll(v: object, polled: bool, codec: Codec | None, err: _Errors) -> tuple[bytes, ...]:
    if v is None:
        if polled:
            err.add("poll.commands", "the poll commands of a polled instrument", "missing")
        return ()
    if not isinstance(v, dict):
        err.add("poll", "a table with commands = [...]", v)
        return ()
    for key in sorted(set(v) - {"commands"}):
        err.add(f"poll.{key}", "no such field (known: commands)", None)
    cmds = v.get("commands")
    if not isinstance(cmds, list) or not cmds or not all(isinstance(c, str) and c for c in cmds):
        err.add("poll.commands", "a non-empty list of request strings", cmds)
        return ()
    if codec is not None and codec.answer is None:
        err.add("poll", f"a protocol that answers polls ({codec.name} does not)")
    out: list[bytes] = []
    for c in cmds:
        if c.startswith("hex:"):
            # binary requests (Keller bus frames) as hex bytes: "hex:01 49 01 50 D6"
            try:
                out.append(bytes.fromhex(c[4:]))
            except ValueError:
                err.add("poll.commands", "hex bytes after 'hex:' like 'hex:01 49 01 50 D6'", c)
            continue
        try:
            out.append(c.encode("ascii"))
        except UnicodeEncodeError:
            err.add("poll.commands", "ASCII request strings (\\r\\n for CR LF) or 'hex:..' bytes", c)
    return tuple(out)


# ---------------------------------------------------------------- runtime


@dataclass(frozen=True)
class Emitted:
    """One message an instrument sent: when, which, the bytes, and the sample behind them."""

    t_ns: int
    message: str
    data: bytes
    sample: Any


class InstrumentStream:
    """The byte stream of one instrument: call :meth:`on_sample` once per instrument epoch.

    Messages come out in the profile's order; a message with ``every = N`` goes out on every Nth
    epoch (the first epoch included), one with its own ``rate_hz`` on the first epoch at or after each
    tick of its own absolute schedule (so a rate that does not divide the instrument's is honoured on
    average, without drift).
    """

    def __init__(self, profile: InstrumentProfile, registry: CodecRegistry | None = None) -> None:
        self.profile = profile
        self.codec = profile.codec(registry)
        self._plan = [
            (m, self.codec.encoder(m.name), self.codec.sample_types[m.name]) for m in profile.messages
        ]
        self._epoch = 0
        self._t0_ns: int | None = None
        self._ticks = [0] * len(self._plan)
        self.messages_sent = 0
        self.bytes_sent = 0

    @property
    def sample_types(self) -> set[type]:
        """The sample classes this instrument needs (one per message type it sends)."""
        return {st for _, _, st in self._plan}

    def on_sample(self, t_ns: int, samples: Mapping[type, Any]) -> list[Emitted]:
        """The messages due at this epoch, encoded. ``samples`` maps sample class to the current sample.

        A message whose sample is absent from ``samples`` (the sensor produced none this epoch) is skipped.
        """
        if self._t0_ns is None:
            self._t0_ns = t_ns
        out: list[Emitted] = []
        if self.profile.polled:
            self._epoch += 1
            return out
        for i, (spec, enc, st) in enumerate(self._plan):
            if spec.rate_hz is not None:
                due = self._t0_ns + round(self._ticks[i] * 1e9 / spec.rate_hz)
                if t_ns < due:
                    continue
                # catch up without bursts: skip to the first tick after now
                while self._t0_ns + round(self._ticks[i] * 1e9 / spec.rate_hz) <= t_ns:
                    self._ticks[i] += 1
            elif self._epoch % spec.every:
                continue
            sample = samples.get(st)
            if sample is None:
                continue
            data = enc(sample, self.profile.options)
            out.append(Emitted(t_ns, spec.name, data, sample))
            self.messages_sent += 1
            self.bytes_sent += len(data)
        self._epoch += 1
        return out

    def answer(self, request: bytes, samples: Mapping[type, Any]) -> bytes | None:
        """The instrument's reply to a poll request, or None when the request is not for it."""
        if self.codec.answer is None:
            return None
        for _, _, st in self._plan:
            sample = samples.get(st)
            if sample is None:
                continue
            reply = self.codec.answer(request, sample, self.profile.options)
            if reply is not None:
                self.messages_sent += 1
                self.bytes_sent += len(reply)
                return reply
        return None
