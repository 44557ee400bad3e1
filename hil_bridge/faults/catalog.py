"""Every fault the bridge can inject: ONE table (name, level, what it applies to, its parameters, what it
does), shared by the script validator, the injectors and ``hil-bridge faults list``.

Levels, each applied where the real fault happens:

* ``sample``: the sensor's reading is wrong or missing before it is encoded (the instrument misbehaves);
  a :data:`~hil_bridge.run.peer.SampleHook`.
* ``byte``: the encoded bytes are damaged on the wire (cable, connector, UART, CAN controller); a
  :class:`~hil_bridge.transports.base.Wrapper` around the instrument's port.
* ``link``: the flight-computer link loses, delays or repeats actuator commands and acknowledgements;
  a wrapper around the flight-computer port.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

__all__ = ["FAULTS", "FaultKind", "Param"]

Level = Literal["sample", "byte", "link"]


@dataclass(frozen=True)
class Param:
    """One parameter of a fault: its default, allowed range (numbers) or choices (strings), unit, meaning."""

    default: float | str | None
    help: str
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    choices: tuple[str, ...] = ()

    @property
    def is_text(self) -> bool:
        return bool(self.choices) or isinstance(self.default, str)


@dataclass(frozen=True)
class FaultKind:
    """One fault: ``sensors`` are the sensor kinds it applies to (empty: any), ``transport`` the port items
    (``bytes`` streams, ``can`` frames, or both)."""

    name: str
    level: Level
    help: str
    params: Mapping[str, Param] = field(default_factory=dict)
    sensors: tuple[str, ...] = ()
    transport: tuple[str, ...] = ("bytes", "can")
    reaction: str = ""
    """What a flight computer should do about it (the loopback one's expected reaction)."""


_PROB = Param(1.0, "probability per message (or sample) while the fault is active", 0.0, 1.0)
_DIRECTION = Param("commands", "which way: commands (flight computer to bridge), acks (bridge to flight "
                   "computer) or both", choices=("commands", "acks", "both"))
_FIELD = Param("", "the sample field to change (a float field of the sensor's sample; empty: the sensor's main "
               "reading: pressure_dbar, range_m, lat_deg, heading_true_deg, ...)")

_TABLE: tuple[FaultKind, ...] = (
    # ------------------------------------------------------------------ sample level
    FaultKind("dropout", "sample", "the instrument goes silent: no message at all", {"prob": _PROB},
              reaction="carries on without the sensor (dead reckoning, last value) and notices the silence"),
    FaultKind("stuck", "sample", "the reading freezes at its value when the fault starts (time stamps go on)",
              reaction="flags a reading that stopped changing"),
    FaultKind("bias", "sample", "a step offset plus a drift added to one field",
              {"field": _FIELD, "step": Param(0.0, "offset at the start (field's unit)", -1e6, 1e6),
               "drift_per_s": Param(0.0, "growth of the offset per second (field's unit/s)", -1e4, 1e4)}),
    FaultKind("noise", "sample", "a burst of Gaussian noise on one field",
              {"field": _FIELD, "sigma": Param(1.0, "standard deviation (field's unit)", 0.0, 1e6)}),
    FaultKind("gps_denial", "sample", "no fix at the surface (jamming, antenna awash): messages say no fix",
              sensors=("gps",),
              reaction="waits at the surface for its fixes up to its timeout, then dives on dead reckoning"),
    FaultKind("gps_clock_jump", "sample", "the receiver's UTC jumps by jump_s (a leap-second or week-rollover bug)",
              {"jump_s": Param(3600.0, "jump of the UTC time stamps (s)", -1e9, 1e9, "s")}, sensors=("gps",)),
    FaultKind("dvl_bottom_loss", "sample", "the DVL loses bottom lock: water track only", sensors=("dvl",),
              reaction="dead-reckons on water track or the flight model"),
    FaultKind("dvl_false_bottom", "sample", "the DVL locks on a false bottom (a thermocline, fish) range_m below",
              {"range_m": Param(5.0, "range of the false bottom (m)", 0.1, 500.0, "m")}, sensors=("dvl",),
              reaction="climbs early: the bottom seems close"),
    FaultKind("altimeter_false_bottom", "sample", "the altimeter sees a false bottom at range_m",
              {"range_m": Param(3.0, "range reported (m)", 0.1, 500.0, "m")}, sensors=("altimeter",),
              reaction="climbs early: the bottom seems close"),
    FaultKind("altimeter_multipath", "sample", "a second-bounce echo: the range reported is factor times the true one",
              {"factor": Param(2.0, "range multiplier", 1.0, 10.0), "prob": _PROB}, sensors=("altimeter",)),
    FaultKind("usbl_outage", "sample", "the USBL gets no reply from the glider's transponder: fixes marked invalid",
              sensors=("usbl",)),
    FaultKind("pressure_offset", "sample", "the pressure sensor reads offset_dbar high (depth follows)",
              {"offset_dbar": Param(1.0, "offset (dbar, about 1 m per dbar)", -100.0, 100.0, "dbar")},
              sensors=("pressure",)),
    # ------------------------------------------------------------------ byte level
    FaultKind("bit_flips", "byte", "random bits of the bytes (or CAN data) inverted",
              {"rate": Param(1e-4, "probability per bit", 0.0, 0.5)},
              reaction="rejects the message on its checksum and counts it"),
    FaultKind("truncate", "byte", "a message cut short (the rest lost, as a line that stops mid-way)",
              {"prob": _PROB}, transport=("bytes",), reaction="rejects the message and resynchronises"),
    FaultKind("split", "byte", "a message written in two parts, gap_s apart",
              {"prob": _PROB, "gap_s": Param(0.5, "time between the parts (s)", 0.0, 60.0, "s")},
              transport=("bytes",), reaction="reassembles the message (a reader must not assume one read, one line)"),
    FaultKind("garbage", "byte", "random bytes inserted between messages (line noise, a mis-set talker)",
              {"prob": _PROB, "max_bytes": Param(16.0, "at most this many bytes per insertion", 1.0, 4096.0)},
              transport=("bytes",), reaction="skips to the next message start and counts what it dropped"),
    FaultKind("wrong_baud", "byte", "the bytes as a UART set to reader_baud sees a line sent at the port's baud",
              {"reader_baud": Param(4800.0, "the reader's speed (bits/s)", 300.0, 4_000_000.0, "bit/s"),
               "line_baud": Param(0.0, "the line's speed (bits/s; 0: the instrument profile's baud)", 0.0,
                                  4_000_000.0, "bit/s")},
              transport=("bytes",), reaction="sees only garbage (framing errors); warns of a baud mismatch"),
    FaultKind("port_cycle", "byte", "the port closes for the fault's duration and reopens (a USB adapter "
              "unplugged): a pty is recreated, readers see the hang-up and must reopen", transport=("bytes", "can"),
              reaction="reopens the port and carries on"),
    FaultKind("can_bus_off", "byte", "the instrument's CAN controller goes bus-off: no frames", transport=("can",),
              reaction="notices the silence (the PGN times out)"),
    FaultKind("can_error_frames", "byte", "CAN error frames on the bus between data frames",
              {"prob": _PROB}, transport=("can",), reaction="counts the error frames and keeps decoding"),
    # ------------------------------------------------------------------ link level
    FaultKind("link_delay", "link", "actuator commands and/or acknowledgements arrive delay_s late",
              {"delay_s": Param(2.0, "delay (s)", 0.0, 600.0, "s"), "direction": _DIRECTION},
              reaction="the bridge sees stale commands (lockstep waits); the watchdog fires past its timeout"),
    FaultKind("link_drop", "link", "actuator commands and/or acknowledgements lost",
              {"prob": _PROB, "direction": _DIRECTION},
              reaction="the flight computer resends on a missing ack; the watchdog fires if commands stop"),
    FaultKind("link_duplicate", "link", "actuator commands and/or acknowledgements delivered twice",
              {"prob": _PROB, "direction": _DIRECTION},
              reaction="a repeated command sequence number is rejected, not flown twice"),
)

FAULTS: Mapping[str, FaultKind] = {f.name: f for f in _TABLE}
"""Every fault by name."""
