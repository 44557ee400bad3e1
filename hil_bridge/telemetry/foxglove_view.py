"""``--foxglove [PORT]``: a live view of the run in Foxglove, through the foxglove-sdk WebSocket server.

Open Foxglove, "Open connection", ``ws://127.0.0.1:8765``, and import the layout shipped beside this
module (:data:`LAYOUT`, ``foxglove_layout.json``): a map with the glider and the vessel, the glider's
3D pose, and plots of depth, attitude and the actuators. Channels (all stamped with the simulation time
as UTC; one server per run, on its own foxglove ``Context``):

==========================  =================================  =======================================
``/<vehicle>/fix``          foxglove.LocationFix (protobuf)    every control cycle: the true position
``/<vehicle>/gps``          foxglove.LocationFix               every GPS sample (what the GPS measured)
``/<vehicle>/pose``         foxglove.PoseInFrame               frame ``map``: ENU metres about the run's
                                                               origin, body FLU
``/<vehicle>/state``        JSON (schema in the advertisement)  depth_m, altitude_m, roll_deg, pitch_deg,
                                                               heading_deg, speed_m_s
``/<vehicle>/actuators``    JSON                               setpoints and achieved values: pump_cc,
                                                               battery_mm, rudder_deg, thruster
==========================  =================================  =======================================

The server binds 127.0.0.1 unless told otherwise (``--foxglove-host``).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.record.msgs import quat_enu_flu
from hil_bridge.run.peer import ALL_SAMPLES, CycleState, Delivered, Peer, RunContext
from sim_core.samples import GpsSample

__all__ = ["LAYOUT", "FoxgloveView", "add_arguments", "make_peers"]

NS = 1_000_000_000
LAYOUT = Path(__file__).with_name("foxglove_layout.json")

STATE_SCHEMA = {"type": "object", "properties": {
    k: {"type": "number"} for k in ("t_s", "depth_m", "altitude_m", "roll_deg", "pitch_deg", "heading_deg",
                                    "speed_m_s")}}
ACTUATOR_SCHEMA = {"type": "object", "properties": {
    g: {"type": "object", "properties": {k: {"type": "number"} for k in ("pump_cc", "battery_mm", "rudder_deg",
                                                                          "thruster")}}
    for g in ("setpoint", "achieved")}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("live view (Foxglove)")
    g.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                   help="serve a Foxglove live view on ws://127.0.0.1:PORT (default 8765)")
    g.add_argument("--foxglove-host", default=None, metavar="HOST", help="address to bind (default 127.0.0.1)")


def make_peers(spec: Any) -> list[Peer]:
    """``--foxglove [PORT]``, else the rig's ``[telemetry] foxglove`` (and ``foxglove_host``)."""
    extra = getattr(spec, "extra", {}) or {}
    tel = getattr(getattr(spec, "rig", None), "telemetry", None)
    port = extra.get("foxglove")
    if port is None and tel is not None:
        port = tel.foxglove_port
    if port is None:
        return []
    host = extra.get("foxglove_host") or (tel.foxglove_host if tel is not None else "127.0.0.1")
    return [FoxgloveView(port=int(port), host=str(host))]


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


class FoxgloveView(Peer):
    """The ``--foxglove`` peer (see the module docstring)."""

    kind = "telemetry"
    subscriptions = ALL_SAMPLES

    def __init__(self, *, port: int = 8765, host: str = "127.0.0.1", name: str = "foxglove") -> None:
        super().__init__(name)
        if not 0 <= port <= 65535:
            raise ConfigError(f"--foxglove {port}: expected a TCP port (0 for any free one)")
        self.port = port
        self.host = host
        self.server: Any = None
        self._fg: Any = None
        self._ch: dict[str, Any] = {}
        self.logged = 0

    @property
    def bound_port(self) -> int:
        """The port the server listens on (the one asked for, or the free one picked for 0)."""
        return int(self.server.port) if self.server is not None else self.port

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        try:
            import foxglove
        except ImportError:
            raise ConfigError("--foxglove needs the foxglove-sdk package (pip install 'glider-hil-bridge[live]')") \
                from None

        self._fg = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f"hil-bridge {ctx.rig_name}", host=self.host, port=self.port,
                                                context=self._fg)
        except Exception as exc:  # the SDK raises its own error types for a port in use
            raise ConfigError(f"--foxglove {self.port}: cannot serve on {self.host}: {exc}") from None
        ctx.log(f"foxglove: live view on ws://{self.host}:{self.bound_port} (layout: {LAYOUT})")

    def close(self) -> None:
        s, self.server = self.server, None
        if s is not None:
            try:
                s.stop()
            except Exception as exc:  # never raise from close
                self.context.log(f"foxglove: stopping the server: {exc}")

    # ------------------------------------------------------------------ channels
    def _channel(self, topic: str, kind: str) -> Any:
        ch = self._ch.get(topic)
        if ch is None:
            import foxglove
            from foxglove.channels import LocationFixChannel, PoseInFrameChannel

            if kind == "fix":
                ch = LocationFixChannel(topic, context=self._fg)
            elif kind == "pose":
                ch = PoseInFrameChannel(topic, context=self._fg)
            else:
                schema = STATE_SCHEMA if kind == "state" else ACTUATOR_SCHEMA
                ch = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self._fg)
            self._ch[topic] = ch
        return ch

    def _utc(self, t_ns: int) -> int:
        ctx = self.context
        return ctx.start_utc_ns + t_ns - ctx.t0_ns

    def _fix(self, topic: str, frame: str, utc: int, where: tuple[float, float, float]) -> None:
        lat, lon, alt = where
        from foxglove.messages import LocationFix, Timestamp

        msg = LocationFix(timestamp=Timestamp(utc // NS, utc % NS), frame_id=frame, latitude=lat, longitude=lon,
                          altitude=alt)
        self._channel(topic, "fix").log(msg, log_time=utc)
        self.logged += 1

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        if self.server is None:
            return
        for d in items:
            s = d.sample
            if isinstance(s, GpsSample) and s.valid:
                self._fix(f"/{d.vehicle}/gps", d.sensor, self._utc(d.t_ns), (s.lat_deg, s.lon_deg, s.alt_msl_m))

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        if self.server is None:
            return
        from foxglove.messages import Pose, PoseInFrame, Quaternion, Timestamp, Vector3

        utc = self._utc(t_ns)
        frame = self.context.frame
        for name, (eta, nu) in {state.vehicle: (state.eta, state.nu), **state.others}.items():
            n, e, dn, roll, pitch, yaw = (float(x) for x in eta[:6])
            self._fix(f"/{name}/fix", name, utc, frame.geodetic_of(n, e, dn))
            qx, qy, qz, qw = quat_enu_flu(roll, pitch, yaw)
            pose = PoseInFrame(timestamp=Timestamp(utc // NS, utc % NS), frame_id="map",
                               pose=Pose(position=Vector3(x=e, y=n, z=-dn),
                                         orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)))
            self._channel(f"/{name}/pose", "pose").log(pose, log_time=utc)
            body = {"t_s": t_ns / NS, "depth_m": dn, "roll_deg": math.degrees(roll), "pitch_deg": math.degrees(pitch),
                    "heading_deg": math.degrees(yaw) % 360.0, "speed_m_s": math.hypot(float(nu[0]), float(nu[1]))}
            self._channel(f"/{name}/state", "state").log(json.dumps(body).encode(), log_time=utc)
            self.logged += 2
        sp = state.setpoints
        a = [float(x) for x in state.actuators[:4]]
        act = {"setpoint": {"pump_cc": sp.pump_cc, "battery_mm": sp.battery_m * 1000.0,
                            "rudder_deg": math.degrees(sp.rudder_rad), "thruster": sp.thruster},
               "achieved": {"pump_cc": _num(a[0]), "battery_mm": _num(a[1] * 1000.0),
                            "rudder_deg": _num(math.degrees(a[2])), "thruster": _num(a[3])}}
        self._channel(f"/{state.vehicle}/actuators", "actuators").log(json.dumps(act).encode(), log_time=utc)
        self.logged += 1

    def summary(self) -> dict[str, Any]:
        return {"foxglove": {"url": f"ws://{self.host}:{self.bound_port}", "messages": self.logged,
                             "layout": str(LAYOUT)}}
