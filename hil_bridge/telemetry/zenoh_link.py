"""Flight-computer link kind ``zenoh``: flight software that speaks zenoh instead of a serial line.

A flight-computer profile with ``link = "zenoh"`` (``device_profiles/flight_computers/generic-zenoh.toml``)
makes the run's flight computer a zenoh endpoint:

* the bridge puts a tick on ``hil/<rig>/<vehicle>/fc/tick`` at the end of each control cycle:
  JSON ``{"t_ms": <simulation ms>, "mode": "R" | "S" | "M" | "L"}`` (the ``$HBTIM`` of the line
  protocol);
* the flight software answers on ``hil/<rig>/<vehicle>/fc/cmd`` with JSON carrying the fields of the
  line protocol's ``$HBACT``, in link units: ``{"seq": 17, "t_ms": 36000, "pump_cc": -250.0,
  "battery_mm": 12.5, "rudder_deg": -5.0, "thruster_pct": 0.0}`` (an absent field keeps its setpoint);
* the profile's mapping, limits, out-of-range policy and watchdog apply as for the other links
  (:class:`~hil_bridge.links.actuators.ActuatorInput`); in lockstep the loop holds until the answer
  to the latest tick is in; each verdict is published on ``hil/<rig>/<vehicle>/fc/ack`` as JSON
  ``{"seq", "status": "A" | "C" | "R", "reason"}``.

The session is the one :func:`~hil_bridge.telemetry.zenoh_peer.open_session` opens (peer mode on
127.0.0.1:17447 or joining a bridge already there; scouting off).
"""

from __future__ import annotations

import json
import math
import threading
from collections import deque
from typing import Any

from hil_bridge.links.actuators import ActuatorInput
from hil_bridge.links.line_protocol import AckStatus, ActuatorCommand
from hil_bridge.links.profile import FlightComputerProfile
from hil_bridge.run.peer import CycleState, FlightComputer, Hold, RunContext
from hil_bridge.telemetry.zenoh_peer import DEFAULT_LISTEN, open_session, zenoh_settings
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["ZenohFlightComputer", "make_link"]

NS = 1_000_000_000
_FIELDS = ("pump_cc", "battery_mm", "rudder_deg", "thruster_pct")
_MODE = {"realtime": "R", "speed": "S", "max": "M", "lockstep": "L"}


def make_link(spec: Any, fc: Any) -> FlightComputer:
    z = zenoh_settings(getattr(spec, "rig", None), getattr(spec, "extra", {}))
    return ZenohFlightComputer(fc.profile, listen=z.listen, connect=list(z.connect))


def command_from_json(payload: bytes) -> ActuatorCommand:
    """The command in one ``fc/cmd`` payload. Raises ValueError (bad JSON, types, missing seq)."""
    body = json.loads(payload)
    if not isinstance(body, dict) or "seq" not in body:
        raise ValueError("expected a JSON object with seq")
    seq = body["seq"]
    t_ms = body.get("t_ms")
    if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
        raise ValueError("seq: expected an integer >= 0")
    if t_ms is not None and (isinstance(t_ms, bool) or not isinstance(t_ms, int)):
        raise ValueError("t_ms: expected an integer")
    values: dict[str, float | None] = {}
    for f in _FIELDS:
        v = body.get(f)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise ValueError(f"{f}: expected a number")
        values[f] = None if v is None else float(v)
    return ActuatorCommand(seq, t_ms, **values)


class ZenohFlightComputer(FlightComputer):
    """The ``zenoh`` link kind (see the module docstring)."""

    def __init__(self, profile: FlightComputerProfile, *, listen: str = DEFAULT_LISTEN,
                 connect: list[str] | None = None, vehicle: str = "glider", name: str = "flight_computer") -> None:
        super().__init__(name)
        self.profile = profile
        self.listen = listen
        self.connect = list(connect or [])
        self.vehicle = vehicle
        self.input = ActuatorInput(profile)
        self.session: Any = None
        self._decls: list[Any] = []
        self._lock = threading.Lock()
        self._inbox: deque[bytes] = deque(maxlen=10_000)
        self._last_tick_ns: int | None = None
        self._acked_ns: int | None = None
        self._prefix = ""
        self._tick_pub: Any = None
        self._ack_pub: Any = None

    @property
    def setpoints(self) -> ActuatorSetpoints:
        return self.input.setpoints

    @property
    def acked_ns(self) -> int | None:
        return self._acked_ns

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        import zenoh

        self.input.last_valid_ns = ctx.t0_ns
        self._prefix = f"hil/{ctx.rig_name}/{self.vehicle}/fc"
        self.session = open_session(self.listen, self.connect)
        enc = zenoh.Encoding.APPLICATION_JSON
        self._tick_pub = self.session.declare_publisher(f"{self._prefix}/tick", encoding=enc)
        self._ack_pub = self.session.declare_publisher(f"{self._prefix}/ack", encoding=enc)
        self._decls = [self._tick_pub, self._ack_pub,
                       self.session.declare_subscriber(f"{self._prefix}/cmd", self._on_cmd)]

    def _on_cmd(self, sample: Any) -> None:  # zenoh's thread: queue only
        with self._lock:
            self._inbox.append(sample.payload.to_bytes())

    def service(self, t_ns: int) -> None:
        with self._lock:
            items = list(self._inbox)
            self._inbox.clear()
        for payload in items:
            try:
                cmd = command_from_json(payload)
            except (ValueError, UnicodeDecodeError) as exc:
                self.input.reject(f"bad command: {exc}")
                self._ack(None, AckStatus.REJECTED, str(exc))
                continue
            if any(v is not None and not math.isfinite(v) for v in (getattr(cmd, f) for f in _FIELDS)):
                self.input.reject("not finite")
                self._ack(cmd.seq, AckStatus.REJECTED, "not finite")
                continue
            verdict = self.input.apply(cmd, t_ns)
            self._ack(cmd.seq, verdict.status, verdict.reason)
            if verdict.status is not AckStatus.REJECTED and cmd.t_ms is not None:
                t = cmd.t_ms * 1_000_000
                self._acked_ns = t if self._acked_ns is None else max(self._acked_ns, t)

    def _ack(self, seq: int | None, status: AckStatus, reason: str) -> None:
        if self._ack_pub is not None:
            self._ack_pub.put(json.dumps({"seq": seq, "status": status.value, "reason": reason}).encode())

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        if self._tick_pub is None:
            return
        mode = _MODE.get(str(getattr(self.context.mode, "value", self.context.mode)), "M")
        self._tick_pub.put(json.dumps({"t_ms": t_ns // 1_000_000, "mode": mode}).encode())
        self._last_tick_ns = t_ns - t_ns % 1_000_000

    def holds(self, t_ns: int) -> Hold | None:
        if not self.profile.lockstep or self._last_tick_ns is None:
            return None
        if self._acked_ns is None or self._acked_ns < self._last_tick_ns:
            return Hold("lockstep", f"zenoh flight computer: no answer to the tick at {self._last_tick_ns / NS:g} s")
        return None

    def check_watchdog(self, t_ns: int) -> str | None:
        ev = self.input.check(t_ns)
        if ev is None:
            return None
        return (f"no valid command for {ev.silent_ns / NS:.1f} s at t={t_ns / NS:.3f} s: failsafe "
                f"{ev.failsafe.value}")

    def summary(self) -> dict[str, Any]:
        return {"flight_computer": {"link": "zenoh", "key": self._prefix, **self.input.summary()}}

    def close(self) -> None:
        s, self.session = self.session, None
        if s is None:
            return
        import contextlib

        for d in self._decls:
            with contextlib.suppress(Exception):
                d.undeclare()
        self._decls = []
        with contextlib.suppress(Exception):
            s.close()
