"""Actuator commands and time ticks as CAN frames described by a DBC file (cantools).

The shipped ``device_profiles/flight_computers/glider_actuators.dbc`` defines

* ``FcActuatorCommand`` (0x210, 8 bytes, flight computer -> bridge): ``cycle`` u8, ``pump_cc``
  i16 x 0.1 cc, ``battery_mm`` i16 x 0.01 mm, ``rudder_deg`` i12 x 0.1 deg, ``thruster_pct`` i12 x
  0.1 %: the same fields, in the same link units, as the line protocol's ``$HBACT``;
* ``BridgeTime`` (0x220, 6 bytes, bridge -> flight computer): ``t_ms`` u32, ``mode`` u8 (0 realtime,
  1 speed, 2 max, 3 lockstep), ``cycle`` u8 = ticks sent so far modulo 256.

A command's ``cycle`` echoes the tick it answers; the bridge maps it back to that tick's ``t_ms``
(for lockstep), so a CAN command decodes into the same
:class:`~hil_bridge.links.line_protocol.ActuatorCommand` as a line, with ``seq = cycle``.
Signal names come from the profile's ``[can]`` table; field names must match the line protocol's.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from hil_bridge.errors import ConfigError, DecodeError
from hil_bridge.links.line_protocol import ACT_FIELDS, ActuatorCommand
from hil_bridge.links.profile import CanSettings
from hil_bridge.transports.can_bus import CanFrame

__all__ = ["MODE_CODES", "CanActuatorCodec", "CanTick"]

MODE_CODES = {"R": 0, "S": 1, "M": 2, "L": 3}
"""Line-protocol mode letter -> ``BridgeTime.mode`` value."""
_MODE_LETTERS = {v: k for k, v in MODE_CODES.items()}
END_REASONS = {"duration": 0, "flight": 1, "sigint": 2, "sigterm": 2, "error": 3}
"""First word of the run's end reason -> ``BridgeEnd.reason`` (255: anything else)."""


class CanTick(NamedTuple):
    """A decoded ``BridgeTime`` frame."""

    t_ms: int
    mode: str
    cycle: int


class CanActuatorCodec:
    """Encodes and decodes the two actuator-link messages of a DBC; remembers tick times by cycle."""

    def __init__(self, settings: CanSettings) -> None:
        import cantools

        try:
            db: Any = cantools.database.load_file(str(settings.dbc))
            self._cmd: Any = db.get_message_by_name(settings.command)
            self._time: Any = db.get_message_by_name(settings.time)
        except (KeyError, OSError, cantools.database.UnsupportedDatabaseFormatError) as exc:
            raise ConfigError(f"{settings.dbc}: cannot use the DBC: {exc}".replace("\n", " ")) from exc
        names = {s.name for s in self._cmd.signals}
        missing = [f.name for f in ACT_FIELDS if f.name not in names] + ([] if "cycle" in names else ["cycle"])
        if missing:
            raise ConfigError(f"{settings.dbc}: {settings.command}: missing signals {', '.join(missing)}")
        try:  # optional: a DBC without it simply has no end-of-run frame
            self._end: Any = db.get_message_by_name("BridgeEnd")
        except KeyError:
            self._end = None
        self.command_id = int(self._cmd.frame_id)
        self.time_id = int(self._time.frame_id)
        self._cmd_ext = bool(self._cmd.is_extended_frame)
        self._time_ext = bool(self._time.is_extended_frame)
        self.ticks = 0
        self._tick_ms: list[int | None] = [None] * 256

    # ------------------------------------------------------------------ bridge side
    def encode_tick(self, t_ms: int, mode: str) -> CanFrame:
        """The ``BridgeTime`` frame for this tick (and remember its time under its cycle number)."""
        cycle = self.ticks % 256
        self._tick_ms[cycle] = t_ms
        self.ticks += 1
        data = self._time.encode({"t_ms": t_ms, "mode": MODE_CODES[mode], "cycle": cycle})
        return CanFrame(self.time_id, bytes(data), self._time_ext)

    def encode_end(self, t_ms: int, reason: str) -> CanFrame | None:
        """The ``BridgeEnd`` frame (the line protocol's ``$HBEND``), or None when the DBC has none."""
        if self._end is None:
            return None
        code = END_REASONS.get(reason.split(" ", maxsplit=1)[0].lower(), 255)
        return CanFrame(int(self._end.frame_id), bytes(self._end.encode({"t_ms": t_ms, "reason": code})),
                        bool(self._end.is_extended_frame))

    def decode_command(self, frame: CanFrame) -> ActuatorCommand:
        """An ``FcActuatorCommand`` frame as a command. Raises :class:`DecodeError` for anything else."""
        if frame.can_id != self.command_id or frame.extended != self._cmd_ext:
            raise DecodeError("not an actuator command frame")
        if len(frame.data) != self._cmd.length:
            raise DecodeError(f"actuator command frame of {len(frame.data)} bytes, expected {self._cmd.length}")
        try:
            v = self._cmd.decode(frame.data, decode_choices=False)
        except Exception as exc:  # cantools raises assorted errors on bad data
            raise DecodeError(f"actuator command frame: {exc}") from exc
        cycle = int(v["cycle"])
        values = {f.name: float(v[f.name]) for f in ACT_FIELDS}
        return ActuatorCommand(cycle, self._tick_ms[cycle], **values)

    # ------------------------------------------------------------------ flight-computer side
    def encode_command(self, cmd: ActuatorCommand) -> CanFrame:
        """The frame for a command (``seq`` is sent as the 8-bit cycle; ``None`` fields as 0).

        Raises :class:`ValueError` for values the signals cannot carry.
        """
        values: dict[str, float] = {f.name: getattr(cmd, f.name) or 0.0 for f in ACT_FIELDS}
        values["cycle"] = cmd.seq % 256
        try:
            data = self._cmd.encode(values, scaling=True, strict=True)
        except Exception as exc:  # cantools EncodeError for out-of-range signals
            raise ValueError(f"cannot encode actuator command: {exc}") from exc
        return CanFrame(self.command_id, bytes(data), self._cmd_ext)

    def decode_tick(self, frame: CanFrame) -> CanTick:
        """A ``BridgeTime`` frame. Raises :class:`DecodeError`."""
        if frame.can_id != self.time_id or len(frame.data) != self._time.length:
            raise DecodeError("not a bridge time frame")
        v = self._time.decode(frame.data, decode_choices=False)
        mode = _MODE_LETTERS.get(int(v["mode"]))
        if mode is None:
            raise DecodeError("bridge time frame: unknown mode")
        return CanTick(int(v["t_ms"]), mode, int(v["cycle"]))
