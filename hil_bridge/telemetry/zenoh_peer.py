"""``--zenoh``: live telemetry of the run over a real zenoh session, commands back, status on request.

Session: zenoh peer mode, listening on ``tcp/127.0.0.1:17447`` (``--zenoh-listen``), multicast
scouting off (``--zenoh-scout`` turns it on), ``--zenoh-connect`` to other peers or a router
(``--zenoh-mode client``: only to its router, listening nowhere). A rig's ``[telemetry]`` table says
the same (``zenoh = true`` publishes without ``--zenoh``; :class:`ZenohSettings`); the command line
wins where it says something. When
the listening port is taken (another bridge on this machine listens there), the session connects to
it instead and listens on a free port: several bridges on one machine find each other with no option.

Key expressions (``<rig>`` is the rig's name, ``<vehicle>`` ``glider`` or ``ship``):

==========================================  ==================================================================
``hil/<rig>/<vehicle>/state``               JSON every ``1/--zenoh-rate`` simulated seconds: ``t_s``,
                                            ``utc``, ``lat``, ``lon``, ``depth_m``, ``north_m``, ``east_m``,
                                            ``roll_deg``, ``pitch_deg``, ``heading_deg``, ``u_m_s``, ``v_m_s``,
                                            ``w_m_s`` and (controlled vehicle) ``setpoints``, ``actuators``
``hil/<rig>/<vehicle>/state/cdr``           the same as nav_msgs/Odometry, CDR (encoding
                                            ``application/cdr;nav_msgs/msg/Odometry``)
``hil/<rig>/<vehicle>/<sensor>``            JSON of every sample (the :mod:`sim_core.samples` fields; nan:
                                            null)
``hil/<rig>/<vehicle>/<sensor>/<kind>/cdr`` the sample as its ROS message (see :mod:`hil_bridge.record.msgs`)
``hil/<rig>/events``                        JSON ``{t_s, kind, text}``: every line the run logs (watchdog,
                                            link), the end of the run
``hil/<rig>/<vehicle>/cmd/actuators``       (subscribed) JSON ``{pump_cc, battery_m, rudder_rad, thruster}``
``hil/<rig>/<vehicle>/cmd/mission``         (subscribed) JSON, any object (``{"command": "abort"}``, ...)
``hil/<rig>/status``                        (queryable) JSON: rig, time, mode, last state per vehicle,
                                            counts, the last commands, the remote vehicles seen
==========================================  ==================================================================

Commands are queued (:meth:`ZenohPeer.take_commands`) and counted; a command that is not a JSON
object is counted as rejected. States of vehicles published by OTHER rigs (``hil/*/*/state``) are
kept in :attr:`ZenohPeer.remote`; those named by ``--zenoh-track RIG/VEHICLE[=ID]`` are vehicles of this
run's world too (:class:`~sim_core.vehicles.remote.RemoteVehicle`, fed in :meth:`ZenohPeer.service`), which
the vessel's USBL tracks as transponder ``ID``: a fleet is one bridge process per glider, e.g.::

    hil-bridge run loopback --zenoh --zenoh-track glider2/glider=2      # the vessel and glider 1
    hil-bridge run other-glider.toml --zenoh --zenoh-name glider2      # glider 2, another process
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import threading
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.run.peer import ALL_SAMPLES, CycleState, Delivered, Peer, RunContext

__all__ = ["ZenohPeer", "ZenohSettings", "add_arguments", "make_peers", "open_session", "zenoh_settings"]

NS = 1_000_000_000
DEFAULT_LISTEN = "tcp/127.0.0.1:17447"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("live telemetry (zenoh; a rig's [telemetry] table says the same, these win)")
    g.add_argument("--zenoh", action=argparse.BooleanOptionalAction, default=None,
                   help="publish the run on zenoh (keys hil/<rig>/<vehicle>/...); --no-zenoh: not even if the rig "
                        "says so")
    g.add_argument("--zenoh-listen", default=None, metavar="ENDPOINT",
                   help=f"where the zenoh peer listens (default {DEFAULT_LISTEN})")
    g.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                   help="a zenoh peer or router to connect to (repeatable)")
    g.add_argument("--zenoh-mode", choices=("peer", "client"), default=None,
                   help="the session's mode (default peer; a client connects to its router, --zenoh-connect)")
    g.add_argument("--zenoh-rate", type=float, default=None, metavar="HZ",
                   help="vehicle states per simulated second (default 1)")
    g.add_argument("--zenoh-scout", action=argparse.BooleanOptionalAction, default=None,
                   help="turn multicast scouting on (off by default)")
    g.add_argument("--zenoh-no-cdr", action="store_true", default=None, help="publish JSON only (no CDR copies)")
    g.add_argument("--zenoh-ros2", nargs="?", type=int, const=0, default=None, metavar="DOMAIN",
                   help="also publish the CDR copies as ROS 2 rmw_zenoh does (keys DOMAIN/<topic>/<type>/<hash>, "
                        "attachment, liveliness), in ROS domain DOMAIN (default 0)")
    g.add_argument("--zenoh-name", metavar="NAME", default=None,
                   help="the <rig> of the keys (default: the rig's name; one per bridge process of a fleet)")
    g.add_argument("--zenoh-track", action="append", default=[], dest="remote_vehicles",
                   metavar="RIG/VEHICLE[=ID]",
                   help="put another bridge's vehicle (heard on hil/RIG/VEHICLE/state) into this world, where "
                        "the vessel's USBL tracks it as transponder ID (default 2, 3, ...); implies --zenoh")


@dataclass(frozen=True)
class ZenohSettings:
    """The zenoh options of one run: the command line's where it gives them, else the rig's ``[telemetry]``
    (:class:`~hil_bridge.rig.TelemetrySpec`), else the defaults."""

    enabled: bool = False
    listen: str = DEFAULT_LISTEN
    connect: tuple[str, ...] = ()
    mode: str = "peer"
    rate_hz: float = 1.0
    scout: bool = False
    cdr: bool = True
    name: str | None = None
    track: tuple[str, ...] = ()
    """``RIG/VEHICLE[=ID]`` of other bridges this world holds (empty when zenoh is off)."""
    ros2_domain: int | None = None
    """The ROS domain of the rmw_zenoh layout (:mod:`hil_bridge.telemetry.rmw`), None: not published."""


def zenoh_settings(rig: Any, extra: Mapping[str, Any] | None) -> ZenohSettings:
    """Resolve :class:`ZenohSettings` for ``rig`` and the command line's ``extra`` (argparse dests)."""
    from hil_bridge.rig import TelemetrySpec

    x = dict(extra or {})
    tel = getattr(rig, "telemetry", None) or TelemetrySpec()

    def pick(key: str, default: Any) -> Any:
        v = x.get(key)
        return default if v is None or v == [] else v

    track = tuple(str(v) for v in pick("remote_vehicles", list(tel.track)))
    on = x.get("zenoh")
    enabled = bool(tel.zenoh or track) if on is None else bool(on)
    no_cdr = x.get("zenoh_no_cdr")
    return ZenohSettings(
        enabled=enabled, listen=str(pick("zenoh_listen", tel.listen or DEFAULT_LISTEN)),
        connect=tuple(str(v) for v in pick("zenoh_connect", list(tel.connect))), mode=str(pick("zenoh_mode", tel.mode)),
        rate_hz=float(pick("zenoh_rate", tel.state_rate_hz)), scout=bool(pick("zenoh_scout", tel.scout)),
        cdr=tel.cdr if no_cdr is None else not no_cdr, name=pick("zenoh_name", tel.name),
        track=track if enabled else (), ros2_domain=pick("zenoh_ros2", tel.ros2_domain))


def make_peers(spec: Any) -> list[Peer]:
    z = zenoh_settings(getattr(spec, "rig", None), getattr(spec, "extra", {}))
    if not z.enabled:
        return []
    return [ZenohPeer(listen=z.listen, connect=z.connect, rate_hz=z.rate_hz, scout=z.scout, cdr=z.cdr,
                      prefix_name=z.name, mode=z.mode, ros2_domain=z.ros2_domain)]


def _config(listen: Sequence[str], connect: Sequence[str], scout: bool, mode: str = "peer") -> Any:
    import zenoh

    cfg: dict[str, Any] = {"mode": mode, "connect": {"endpoints": list(connect)},
                           "scouting": {"multicast": {"enabled": scout}}}
    if mode == "peer":
        cfg["listen"] = {"endpoints": list(listen)}
    return zenoh.Config.from_json5(json.dumps(cfg))


def open_session(listen: str = DEFAULT_LISTEN, connect: Sequence[str] = (), scout: bool = False,
                 mode: str = "peer") -> Any:
    """A zenoh session as the module docstring says: a peer listens, or joins the bridge already listening
    there; a client connects to its router (``connect``) and listens nowhere."""
    import zenoh

    if mode not in ("peer", "client"):
        raise ConfigError(f"--zenoh-mode {mode!r}: expected peer or client")
    if mode == "client":
        if not connect:
            raise ConfigError("--zenoh-mode client: give the router to connect to (--zenoh-connect ENDPOINT)")
        try:
            return zenoh.open(_config([], connect, scout, "client"))
        except zenoh.ZError as exc:
            raise ConfigError(f"--zenoh: cannot open a client session to {', '.join(connect)}: {exc}") from None
    try:
        return zenoh.open(_config([listen] if listen else [], connect, scout))
    except zenoh.ZError as first:
        if not listen.startswith("tcp/"):
            raise ConfigError(f"--zenoh-listen {listen}: {first}") from None
        host = listen[4:].rsplit(":", 1)[0]
        try:
            return zenoh.open(_config([f"tcp/{host}:0"], [*connect, listen], scout))
        except zenoh.ZError as exc:
            raise ConfigError(f"--zenoh: cannot open a session on {listen}: {first}; joining it: {exc}") from None


def _jsonable(v: Any) -> Any:
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    return v


def sample_json(sample: Any, t_s: float | None = None) -> bytes:
    """A sample dataclass as JSON: its fields (nan and inf as null), ``type`` its class name, ``t_s``."""
    cls = type(sample)
    d = {f.name: _jsonable(getattr(sample, f.name)) for f in dataclasses.fields(sample)}
    d["type"] = cls.__name__
    if t_s is not None:
        d["t_s"] = t_s
    return json.dumps(d, separators=(",", ":")).encode()


class ZenohPeer(Peer):
    """The ``--zenoh`` peer: see the module docstring."""

    kind = "telemetry"
    subscriptions = ALL_SAMPLES

    def __init__(self, *, listen: str = DEFAULT_LISTEN, connect: Sequence[str] = (), rate_hz: float = 1.0,
                 scout: bool = False, cdr: bool = True, name: str = "zenoh", prefix_name: str | None = None,
                 mode: str = "peer", ros2_domain: int | None = None) -> None:
        super().__init__(name)
        self.mode = mode
        self.ros2_domain = ros2_domain
        """Also publish the CDR copies as ROS 2 rmw_zenoh does, in this ROS domain (:mod:`.rmw`); None: not."""
        self._rmw: Any = None
        if prefix_name is not None and (not prefix_name or any(c in prefix_name for c in "/*$#?")):
            raise ConfigError(f"--zenoh-name {prefix_name!r}: expected one key chunk (no / * $ # ?)")
        self.prefix_name = prefix_name
        self.fed: dict[str, int] = {}
        """Remote vehicle to how many of its states went into this world."""
        self._fed_utc: dict[str, float] = {}
        if not (rate_hz > 0 and math.isfinite(rate_hz)):
            raise ConfigError(f"--zenoh-rate {rate_hz}: expected a rate > 0 Hz")
        self.listen = listen
        self.connect = list(connect)
        self.scout = scout
        self.cdr = cdr
        self.period_ns = round(NS / rate_hz)
        self.session: Any = None
        self._pubs: dict[str, Any] = {}
        self._decls: list[Any] = []
        self._next_state_ns = 0
        self._lock = threading.Lock()
        self._commands: deque[tuple[str, str, dict[str, Any]]] = deque(maxlen=1000)
        self.counts = {"states": 0, "samples": 0, "events": 0, "commands": 0, "rejected_commands": 0, "queries": 0}
        self.last_state: dict[str, dict[str, Any]] = {}
        self.last_commands: dict[str, dict[str, Any]] = {}
        self.remote: dict[str, dict[str, Any]] = {}
        """``<rig>/<vehicle>`` of other rigs to their latest state (JSON as published)."""
        self._msgs: Any = None
        self._fast: Any = None
        self._log: Callable[[str], None] | None = None
        self._prefix = ""

    # ------------------------------------------------------------------ lifecycle
    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        import zenoh

        self._prefix = f"hil/{self.prefix_name or ctx.rig_name}"
        self.session = open_session(self.listen, self.connect, self.scout, self.mode)
        s = self.session
        self._decls.append(s.declare_subscriber(f"{self._prefix}/*/cmd/*", self._on_command))
        self._decls.append(s.declare_subscriber("hil/*/*/state", self._on_remote_state))
        self._decls.append(s.declare_queryable(f"{self._prefix}/status", self._on_query))
        self._json = zenoh.Encoding.APPLICATION_JSON
        if self.cdr:
            from hil_bridge.record.cdr import FastMessages
            from hil_bridge.record.msgs import MsgFactory, make_typestore

            self._msgs = MsgFactory(make_typestore())
            self._fast = FastMessages(self._msgs.ts, False, self._msgs.next_seq)  # the recorder's packed CDR
            if self.ros2_domain is not None:
                from hil_bridge.telemetry.rmw import RmwPublishers

                self._rmw = RmwPublishers(s, self._msgs.ts, f"hil_bridge_{self._prefix[4:]}", self.ros2_domain)
        elif self.ros2_domain is not None:
            raise ConfigError("--zenoh-ros2: the ROS 2 layout publishes the CDR copies (drop --zenoh-no-cdr)")
        self._next_state_ns = ctx.t0_ns
        self._log = ctx.log
        ctx.log = self._logged

    def close(self) -> None:
        s, self.session = self.session, None
        if s is None:
            return
        if self._rmw is not None:
            self._rmw.close()
        for d in [*self._decls, *self._pubs.values()]:
            with contextlib.suppress(Exception):  # the session may already be going down
                d.undeclare()
        self._decls.clear()
        self._pubs.clear()
        with contextlib.suppress(Exception):
            s.close()

    # ------------------------------------------------------------------ publishing
    def _pub(self, key: str, encoding: Any) -> Any:
        p = self._pubs.get(key)
        if p is None:
            import zenoh

            p = self._pubs[key] = self.session.declare_publisher(
                key, encoding=encoding, congestion_control=zenoh.CongestionControl.DROP, express=True)
        return p

    def _put_json(self, key: str, obj: Any) -> None:
        self._pub(key, self._json).put(json.dumps(obj, separators=(",", ":")).encode())

    def _cdr_sample(self, sensor: str, utc_ns: int, sample: Any) -> list[tuple[str, str, bytes]]:
        """The sample's ROS messages as CDR: packed directly (the recorder's bytes), rosbags where that refuses."""
        from hil_bridge.record.cdr import PACK_ERRORS

        try:
            return self._fast.sample(sensor, utc_ns, sample)
        except PACK_ERRORS:
            out = []
            for suffix, msgtype, msg in self._msgs.sample(sensor, utc_ns, sample):
                try:
                    out.append((suffix, msgtype, bytes(self._msgs.serialize(msg, msgtype))))
                except Exception:  # counted and skipped: telemetry never stops the run
                    self.counts["unencodable"] = self.counts.get("unencodable", 0) + 1
            return out

    def _put_cdr(self, key: str, msgtype: str, data: bytes, utc_ns: int = 0) -> None:
        import zenoh

        p = self._pubs.get(key)
        if p is None:
            p = self._pub(key, zenoh.Encoding.APPLICATION_CDR.with_schema(msgtype))
        p.put(data)
        if self._rmw is not None:  # hil/<rig>/<vehicle>/.../cdr as the ROS 2 topic /<rig>/<vehicle>/...
            from hil_bridge.telemetry.rmw import ros_name

            topic = "/" + "/".join(ros_name(c) for c in key[4:-4].split("/"))
            self._rmw.put(topic, msgtype, data, utc_ns)

    def _utc(self, t_ns: int) -> int:
        ctx = self.context
        return ctx.start_utc_ns + t_ns - ctx.t0_ns

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        if self.session is None:
            return
        for d in items:
            base = f"{self._prefix}/{d.vehicle}/{d.sensor}"
            self._pub(base, self._json).put(sample_json(d.sample, d.t_ns / NS))
            if self._msgs is not None:
                utc = self._utc(d.t_ns)
                for suffix, msgtype, data in self._cdr_sample(d.sensor, utc, d.sample):
                    self._put_cdr(f"{base}/{suffix}/cdr", msgtype, data, utc)
            self.counts["samples"] += 1

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        if self.session is None or t_ns < self._next_state_ns:
            return
        self._next_state_ns = (t_ns // self.period_ns + 1) * self.period_ns
        frame = self.context.frame
        vehicles = {state.vehicle: (state.eta, state.nu), **state.others}
        for name, (eta, nu) in vehicles.items():
            lat, lon, _h = frame.geodetic_of(float(eta[0]), float(eta[1]), float(eta[2]))
            body: dict[str, Any] = {
                "t_s": t_ns / NS, "utc": self._utc(t_ns) / NS, "lat": lat, "lon": lon, "depth_m": float(eta[2]),
                "north_m": float(eta[0]), "east_m": float(eta[1]), "roll_deg": math.degrees(eta[3]),
                "pitch_deg": math.degrees(eta[4]), "heading_deg": math.degrees(eta[5]) % 360.0,
                "u_m_s": float(nu[0]), "v_m_s": float(nu[1]), "w_m_s": float(nu[2])}
            if name == state.vehicle:
                sp = state.setpoints
                body["setpoints"] = {"pump_cc": sp.pump_cc, "battery_m": sp.battery_m, "rudder_rad": sp.rudder_rad,
                                     "thruster": sp.thruster}
                body["actuators"] = [float(x) for x in state.actuators]
            body = _jsonable(body)
            self._put_json(f"{self._prefix}/{name}/state", body)
            if self._msgs is not None:
                self._put_cdr(f"{self._prefix}/{name}/state/cdr", "nav_msgs/msg/Odometry",
                              self._fast.odometry(self._utc(t_ns), name, eta, nu), self._utc(t_ns))
            with self._lock:
                self.last_state[name] = body
            self.counts["states"] += 1

    def event(self, kind: str, text: str, t_ns: int | None = None) -> None:
        if self.session is None or self.ctx is None:
            return
        t = self.ctx.sim_clock() if t_ns is None else t_ns
        self._put_json(f"{self._prefix}/events", {"t_s": t / NS, "kind": kind, "text": text})
        self.counts["events"] += 1

    def _logged(self, line: str) -> None:
        self.event("log", line)
        if self._log is not None:
            self._log(line)

    def on_end(self, t_ns: int, reason: str) -> None:
        self.event("run", f"end: {reason}", t_ns)

    # ------------------------------------------------------------------ input (zenoh's threads)
    def _on_command(self, sample: Any) -> None:
        key = str(sample.key_expr)
        parts = key.split("/")
        vehicle, what = parts[-3], parts[-1]
        try:
            body = json.loads(sample.payload.to_bytes())
            if not isinstance(body, dict):
                raise ValueError("not an object")
            if what == "actuators":
                body = {k: float(body[k]) for k in ("pump_cc", "battery_m", "rudder_rad", "thruster") if k in body}
                if not body or not all(math.isfinite(v) for v in body.values()):
                    raise ValueError("no finite actuator field")
        except (ValueError, TypeError, UnicodeDecodeError):
            with self._lock:
                self.counts["rejected_commands"] += 1
            return
        with self._lock:
            self._commands.append((vehicle, what, body))
            self.last_commands[f"{vehicle}/{what}"] = body
            self.counts["commands"] += 1

    def _on_remote_state(self, sample: Any) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) != 4 or f"hil/{parts[1]}" == self._prefix:
            return
        try:
            body = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        with self._lock:
            self.remote[f"{parts[1]}/{parts[2]}"] = body

    def _on_query(self, query: Any) -> None:
        with self._lock:
            self.counts["queries"] += 1
            ctx = self.ctx
            body = {"rig": ctx.rig_name if ctx else None, "t_s": ctx.sim_clock() / NS if ctx else None,
                    "mode": str(getattr(ctx.mode, "value", ctx.mode)) if ctx else None,
                    "vehicles": dict(self.last_state), "counts": dict(self.counts),
                    "last_commands": dict(self.last_commands), "remote": sorted(self.remote)}
        query.reply(f"{self._prefix}/status", json.dumps(_jsonable(body)).encode())

    def remote_vehicles(self, frame: Any, states: dict[str, dict[str, Any]] | None = None
                        ) -> dict[str, tuple[Any, Any]]:
        """The other rigs' vehicles in this run's local frame: ``<rig>/<vehicle>`` to (eta, nu) as
        :class:`~hil_bridge.run.peer.CycleState` has them (north, east, down, roll, pitch, yaw; body
        u, v, w and zero rates), for a world that puts them beside its own (a vessel's USBL tracking
        the gliders of other processes)."""
        import numpy as np

        if states is None:
            with self._lock:
                states = dict(self.remote)
        out: dict[str, tuple[Any, Any]] = {}
        for name, b in states.items():
            try:
                n, e, _d = frame.ned_of(float(b["lat"]), float(b["lon"]), 0.0)
                eta = np.array([n, e, float(b["depth_m"]), math.radians(float(b["roll_deg"])),
                                math.radians(float(b["pitch_deg"])), math.radians(float(b["heading_deg"]))])
                nu = np.array([float(b["u_m_s"]), float(b["v_m_s"]), float(b["w_m_s"]), 0.0, 0.0, 0.0])
            except (KeyError, TypeError, ValueError):
                continue
            out[name] = (eta, nu)
        return out

    def service(self, t_ns: int) -> None:
        """Hand the remote vehicles of this world (``ctx.remote_vehicles``) their latest states, each
        placed at the simulation time of its UTC (the processes share the UTC of their clocks)."""
        ctx = self.ctx
        if ctx is None or not ctx.remote_vehicles:
            return
        with self._lock:
            fresh = {k: v for k, v in self.remote.items() if k in ctx.remote_vehicles
                     and v.get("utc") is not None and v.get("utc") != self._fed_utc.get(k)}
        if not fresh:
            return
        for name, (eta, nu) in self.remote_vehicles(ctx.frame, fresh).items():
            utc = float(fresh[name]["utc"])
            t_state = round(utc * 1e3) * 1_000_000 - ctx.start_utc_ns + ctx.t0_ns
            try:
                ctx.remote_vehicles[name].set_state(t_state, eta, nu)
            except ValueError:
                continue
            self._fed_utc[name] = utc
            self.fed[name] = self.fed.get(name, 0) + 1

    def take_commands(self) -> list[tuple[str, str, dict[str, Any]]]:
        """The commands received since the last call: (vehicle, ``actuators`` | ``mission``, body)."""
        with self._lock:
            out = list(self._commands)
            self._commands.clear()
        return out

    def summary(self) -> dict[str, Any]:
        with self._lock:
            return {"zenoh": {"prefix": self._prefix, **self.counts, "remote_vehicles": sorted(self.remote),
                              "remote_states_used": dict(self.fed)}}
