"""Cost of the Slocum mission interpreter (``hil_bridge.slocum``): is it cheap beside the loop?

* ``slocum_cycle_us``: microseconds per 4 s control cycle of :meth:`Interpreter.cycle` flying Comet's
  NSB3 mission (12 behaviours: 3 surfaces, goto_list, yo, 4 samples ...) on recorded-like inputs (a yo
  between 3 and 38 m), median of repeats; ``slocum_cycle_us_backse01`` the same for MIT's backse01.
* ``loopback_controller_cycle_us``: the built-in loopback mission controller's ``update`` on the same
  kind of inputs, for comparison (both are a fraction of a 4 s cycle's model and codec work).
* ``rtf_slocum_harness``: simulated seconds per wall second of NSB3 flown against the 6-DOF glider
  directly (no ports, no sensor models: the interpreter and the vehicle model only), 2 h (20 min quick).
* ``rtf_slocum_nsb3_wire``: ``hil-bridge run slocum --mission nsb3.mi`` through the run loop at max speed
  (the shipped rig: GPS, pressure, altimeter, DVL encoded onto their ptys, the extctl and console ptys),
  2 h (20 min quick); ``rtf_loopback_builtin_wire``: the built-in mission's ``rtf_loopback_wire`` measured
  the same way in the same process, beside it. The slocum flight computer is in process: it takes the
  samples from the loop, not from the wire, and no process reads the instrument ptys (their bytes are
  encoded and then dropped as "peer closed"), so its figure has no flight-computer process decoding
  NMEA/PD0 in it; the comparison says the interpreter does not slow the loop, not that a Slocum would
  keep up with the wire.
* ``slocum_on_cycle_us``: the slocum peer's ``on_cycle`` (interpreter cycle, extctl and console work)
  timed inside that run, mean per 4 s cycle; ``slocum_on_cycle_share``: its share of the run's wall time.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from hil_bridge.benchmarks.codecs import median_us

__all__ = ["run"]

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "slocum"
NSB3 = DATA / "glidersim" / "comet" / "nsb3" / "missions" / "nsb3.mi"
BACKSE01 = DATA / "mit-mers-slocum_glider" / "backse01" / "backse01.mi"


def _inputs(n: int) -> list[Any]:
    from hil_bridge.slocum.interpreter import Inputs

    out = []
    for k in range(n):
        t = 4.0 * k
        depth = 20.5 + 17.5 * math.sin(2 * math.pi * t / 550.0)
        out.append(Inputs(t_s=t, depth_m=depth, pitch_rad=-0.4 * math.cos(2 * math.pi * t / 550.0),
                          heading_rad=5.6, altitude_m=41.0 - depth))
    return out


def _cycle_us(path: Path, quick: bool) -> float:
    from hil_bridge.slocum.interpreter import Interpreter
    from hil_bridge.slocum.mission import parse_mission

    inputs = _inputs(2000)
    fc = Interpreter(parse_mission(path), lat0_deg=54.3, lon0_deg=7.4,
                     overrides={"u_mission_param_c": 30.0, "u_mission_param_e": 3.0})
    it = iter(inputs * 100)

    def one() -> None:
        fc.cycle(next(it))

    return median_us(one, number=200 if quick else 1000, repeat=3 if quick else 7)


def _controller_us(quick: bool) -> float:
    from hil_bridge.loopback.controller import Controller, Mission, Nav

    c = Controller(Mission(waypoints=((54.5, 7.2), (54.3, 7.4))), 54.3, 7.4)
    inputs = iter(_inputs(2000) * 100)

    def one() -> None:
        i = next(inputs)
        c.update(Nav(t_s=i.t_s, depth_m=i.depth_m, altitude_m=i.altitude_m, heading_rad=i.heading_rad,
                     pitch_rad=i.pitch_rad))

    return median_us(one, number=200 if quick else 1000, repeat=3 if quick else 7)


def _wire(duration_s: float) -> dict[str, Any]:
    """NSB3 through the run loop (the shipped slocum rig), the slocum peer's on_cycle timed inside it."""
    import tempfile

    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import build_run
    from hil_bridge.run.loop import RunLoop
    from hil_bridge.run.options import RunOptions
    from hil_bridge.slocum.peer import SlocumFlightComputer
    from hil_bridge.timing import Mode

    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        opts = RunOptions(mode=Mode.MAX, duration_s=duration_s, run_dir=Path(tmp), progress=False,
                          extra={"mission": str(NSB3)}, log=lambda s: None)
        built = build_run(load_rig("slocum"), opts)
        peer = next(p for p in built.peers if isinstance(p, SlocumFlightComputer))
        spent = [0.0, 0]
        inner = peer.on_cycle

        def timed(t_ns: int, state: Any) -> None:
            t0 = time.perf_counter()
            inner(t_ns, state)
            spent[0] += time.perf_counter() - t0
            spent[1] += 1

        peer.on_cycle = timed  # type: ignore[method-assign]
        s = RunLoop(built.source, built.peers, built.context, duration_s=duration_s, announce_wait=False).run()
    return {"rtf_slocum_nsb3_wire": s["rtf"], "slocum_wire_sim_s": s["sim_seconds"],
            "slocum_on_cycle_us": round(spent[0] / max(spent[1], 1) * 1e6, 1),
            "slocum_on_cycle_share": round(spent[0] / s["wall_seconds"], 4) if s["wall_seconds"] else None,
            "slocum_wire_error": s["error"]}


def wire(quick: bool) -> dict[str, Any]:
    """The loop figures only: NSB3 on the slocum rig beside the built-in mission on the loopback rig."""
    from hil_bridge.benchmarks.loopback import _one

    duration = 1200.0 if quick else 7200.0
    _wire(40.0)  # numba cache loads and first-tile costs, not timed
    out = _wire(duration)
    out["rtf_loopback_builtin_wire"] = _one("max", duration)["rtf"]
    return out


def run(quick: bool) -> dict[str, Any]:
    if not NSB3.is_file():
        return {"slocum_skipped": f"the real mission files are not at {DATA}"}
    from hil_bridge.slocum.harness import fly
    from hil_bridge.slocum.mission import parse_mission

    out: dict[str, Any] = {
        "slocum_cycle_us": round(_cycle_us(NSB3, quick), 1),
        "slocum_cycle_us_backse01": round(_cycle_us(BACKSE01, quick), 1),
        "loopback_controller_cycle_us": round(_controller_us(quick), 1),
    }
    duration = 1200.0 if quick else 7200.0
    m = parse_mission(NSB3)
    fly(m, lat_deg=54.3, lon_deg=7.4, duration_s=40.0, water_depth_m=41.0)  # numba cache load, not timed
    t0 = time.perf_counter()
    f = fly(m, lat_deg=54.3, lon_deg=7.4, duration_s=duration, water_depth_m=41.0)
    out["rtf_slocum_harness"] = round(float(f.t_s[-1]) / (time.perf_counter() - t0), 1)
    out.update(wire(quick))
    return out
