"""The interface control sheet of a rig: what is on each port, and what the flight computer may command.

Printed at the start of a bench run (with the real port paths) and by ``hil-bridge rig show NAME``: per
instrument port the model, protocol, link (baud and framing, CAN, network), free running at a rate or
polled (the poll command and an example reply, made by the instrument's own codec during the canned
dive), and the message set; then the flight computer's link, control period, watchdog and actuator limits.
"""

from __future__ import annotations

from collections.abc import Mapping

from hil_bridge.instruments.profile import CanLink, InstrumentProfile, NetworkLink, SerialLink
from hil_bridge.rig import Rig

__all__ = ["rig_sheet"]


def _link(p: InstrumentProfile) -> str:
    link = p.link
    if isinstance(link, SerialLink):
        return f"serial {link.baud} {link.framing}"
    if isinstance(link, CanLink):
        return f"CAN {link.bitrate // 1000} kbit/s"
    if isinstance(link, NetworkLink):
        return f"{link.transport.upper()} port {link.port}"
    return "?"


def _example_reply(p: InstrumentProfile) -> str:
    """The instrument's answer to its first poll command at the start of the canned dive."""
    try:
        from hil_bridge.emit.emitter import dive_messages

        em, _ = next(dive_messages(p, duration_s=5.0))
    except (StopIteration, Exception):  # an example is a courtesy: never fail a run for it
        return "(no example)"
    data = em.data if isinstance(em.data, bytes) else b""
    return repr(data.decode("ascii", "backslashreplace"))


def rig_sheet(rig: Rig, addresses: Mapping[str, str] | None = None) -> str:
    """The sheet as text; ``addresses`` (port name to path) where the ports are open."""
    lines = [f"rig {rig.name}: {rig.description}".rstrip(": "), ""]
    for spec in rig.instruments:
        p = spec.profile
        where = (addresses or {}).get(spec.name, spec.port)
        lines.append(f"  {spec.name:<10} {where}")
        lines.append(f"    {p.manufacturer} {p.model} ({p.name}), protocol {p.protocol}, {_link(p)}")
        msgs = ", ".join(m.name if m.every == 1 and m.rate_hz is None else
                         f"{m.name} (every {m.every})" if m.rate_hz is None else f"{m.name} ({m.rate_hz:g} Hz)"
                         for m in p.messages)
        if p.polled:
            polls = ", ".join(repr(c.decode("ascii", "backslashreplace")) for c in p.poll_commands)
            lines.append(f"    polled: send {polls}; it answers {msgs}, e.g. {_example_reply(p)}")
        else:
            lines.append(f"    free running at {p.rate_hz:g} Hz: {msgs}")
    fc = rig.flight_computer
    if fc is not None:
        prof = fc.profile
        where = (addresses or {}).get("flight_computer", fc.port)
        lines += ["", f"  flight computer: {where}", f"    link {prof.link} ({prof.name}), one command per "
                  f"{prof.control_period_s:g} s control cycle{', lockstep' if prof.lockstep else ''}",
                  f"    watchdog: {prof.watchdog_timeout_s:g} s without a valid command -> failsafe "
                  f"{prof.failsafe.value} (out-of-range values: {prof.out_of_range.value})"]
        lines.append("    actuator fields (link units, limits) -> simulator setpoints:")
        for m in prof.mapping:
            lo, hi = sorted((m.to_link(m.min), m.to_link(m.max)))
            lines.append(f"      {m.field:<13} [{lo:.4g}, {hi:.4g}] -> {m.setpoint} = value x {m.scale:.6g} "
                         f"+ {m.offset:g}")
        if fc.loopback:
            lines.append("    (the loopback flight computer flies this rig)")
    lines += _telemetry_lines(rig)
    if rig.replay_map:
        lines += ["", "  replay map (a bag's topic -> the instrument that re-encodes it):"]
        lines += [f"    {topic} -> {inst}" for topic, inst in sorted(rig.replay_map.items())]
    return "\n".join(lines)


def _telemetry_lines(rig: Rig) -> list[str]:
    """The ``[telemetry]`` table as the run would use it (the command line's --zenoh/--foxglove still win)."""
    t = rig.telemetry
    if not t.zenoh and t.foxglove_port is None:
        return []
    out = ["", "  telemetry:"]
    if t.zenoh:
        where = f"listening on {t.listen or 'tcp/127.0.0.1:17447'}" if t.mode == "peer" else "client"
        if t.connect:
            where += f", connecting to {', '.join(t.connect)}"
        out.append(f"    zenoh {t.mode} {where}{', scouting' if t.scout else ''}: keys hil/{t.name or rig.name}/..., "
                   f"states at {t.state_rate_hz:g} Hz{', CDR copies' if t.cdr else ''}")
        if t.ros2_domain is not None:
            out.append(f"    ROS 2 topics as rmw_zenoh lays them out, domain {t.ros2_domain}")
        if t.track:
            out.append(f"    tracks other bridges' vehicles: {', '.join(t.track)}")
    if t.foxglove_port is not None:
        out.append(f"    Foxglove live view on ws://{t.foxglove_host}:{t.foxglove_port}")
    return out
