"""4-beam Janus DVL: beam ranges by ray-cast, bottom track over ground, water track through the water.

Geometry (Teledyne RDI convention, down-looking). Instrument frame: X from beam 1 towards beam 2,
Y from beam 4 towards beam 3, Z up (towards the transducer face, away from the bottom). Beam i
points out of the face at ``beam_angle_deg`` from -Z:

    b1 = (-sin a, 0, -cos a), b2 = (sin a, 0, -cos a), b3 = (0, sin a, -cos a), b4 = (0, -sin a, -cos a).

Beam velocity (positive towards the face) is ``-V . b_i`` and the instrument velocity comes back
through RDI's transform (X = (b1 - b2) / (2 sin a), Y = (b4 - b3) / (2 sin a), Z = sum / (4 cos a),
error = (b1 + b2 - b3 - b4) / (2 sqrt(2) sin a)), so noise added per beam shows up in the error
velocity as on a real instrument. V is the VEHICLE's velocity (over the bottom for bottom track,
through the water for water track), as :class:`~sim_core.samples.DvlSample` documents.

Mounting: ``forward_beam`` (which beam points to the bow), ``alignment_deg`` (a further rotation
about Z, clockwise seen from above), ``mount_pitch_deg`` (the head's pitch in the body, positive
nose-up as ``sim_core``'s pitch: a head that should look straight down at a dive pitch of -26 deg
is mounted at +26). Ship frame: starboard, forward,
up; earth frame: east, north, up (from the vehicle's true attitude).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.errors import ProfileError
from sim_core.samples import NAN, DvlSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times, rotation_body_to_ned
from sim_core.sensors.batch import SampleBatch, slot_builder
from sim_core.sensors.config import SensorConfig, check_positive
from sim_core.sensors.raycast import raycast_many

__all__ = ["BODY_FROM_SHIP", "DvlConfig", "DvlSensor", "beam_to_instrument", "beams_instrument"]

FloatArray = npt.NDArray[np.float64]

BODY_FROM_SHIP = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Ship (starboard, forward, up) to body (forward, starboard, down); its own inverse. Also NED <-> ENU."""

WATER_TRACK_MODES = ("off", "fallback", "always")


def beams_instrument(beam_angle_deg: float) -> FloatArray:
    """Unit beam directions [4, 3] in the instrument frame (pointing out of the face)."""
    a = np.radians(beam_angle_deg)
    s, c = np.sin(a), np.cos(a)
    return np.array([[-s, 0.0, -c], [s, 0.0, -c], [0.0, s, -c], [0.0, -s, -c]])


def beam_to_instrument(beam_angle_deg: float) -> FloatArray:
    """RDI's 4x4 beam-to-instrument matrix: (X, Y, Z, error) = M @ (b1, b2, b3, b4)."""
    a = np.radians(beam_angle_deg)
    ia = 1.0 / (2.0 * np.sin(a))
    ib = 1.0 / (4.0 * np.cos(a))
    d = ia / np.sqrt(2.0)
    return np.array([[ia, -ia, 0.0, 0.0], [0.0, 0.0, -ia, ia], [ib, ib, ib, ib], [d, d, -d, -d]])


@dataclass(frozen=True, slots=True)
class DvlConfig(SensorConfig):
    """A down-looking 4-beam Janus DVL. Velocity noise is per beam (1 sigma, m/s)."""

    rate_hz: float = 2.0
    beam_angle_deg: float = 30.0
    forward_beam: int = 3
    alignment_deg: float = 0.0
    mount_pitch_deg: float = 0.0
    min_range_m: float = 0.5
    max_range_m: float = 80.0
    range_std_m: float = 0.02
    range_resolution_m: float = 0.01
    velocity_std_m_s: float = 0.003
    velocity_bias_m_s: float = 0.0
    velocity_resolution_m_s: float = 0.001
    water_track: str = "fallback"
    water_velocity_std_m_s: float = 0.01
    offset_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    salinity_psu: float = 35.0
    temperature_c: float = 10.0
    sound_speed_m_s: float = 1500.0

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        if not 5.0 <= self.beam_angle_deg <= 45.0:
            raise ProfileError(source, "sensor.beam_angle_deg", "an angle in [5, 45] degrees", self.beam_angle_deg)
        if self.forward_beam not in (1, 2, 3, 4):
            raise ProfileError(source, "sensor.forward_beam", "1, 2, 3 or 4", self.forward_beam)
        if self.water_track not in WATER_TRACK_MODES:
            raise ProfileError(source, "sensor.water_track", "one of " + ", ".join(WATER_TRACK_MODES), self.water_track)
        check_positive(source, "sensor.max_range_m", self.max_range_m)
        for k in ("min_range_m", "range_std_m", "velocity_std_m_s", "water_velocity_std_m_s"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)

    def ship_from_instrument(self) -> FloatArray:
        """Rotation from the instrument frame to the ship frame (about Z)."""
        h = beams_instrument(self.beam_angle_deg)[self.forward_beam - 1, :2]
        # rotate the forward beam's horizontal direction onto ship forward (+y), then the alignment
        # (clockwise seen from above = negative about the up axis)
        g = np.pi / 2 - np.arctan2(h[1], h[0]) - np.radians(self.alignment_deg)
        c, s = np.cos(g), np.sin(g)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def body_from_instrument(self) -> FloatArray:
        """Rotation from the instrument frame to the vehicle body frame (mounting included)."""
        p = np.radians(self.mount_pitch_deg)
        # Fossen's R_y(p): the instrument's attitude in the body, so a vehicle at pitch theta holds
        # the head at pitch theta + p
        ry = np.array([[np.cos(p), 0.0, np.sin(p)], [0.0, 1.0, 0.0], [-np.sin(p), 0.0, np.cos(p)]])
        return ry @ BODY_FROM_SHIP @ self.ship_from_instrument()


_new_dvl = slot_builder(DvlSample)


def _dvl(  # noqa: PLR0917 (a SampleBatch factory takes one row's columns positionally)
    t: int, utc: int, ens: int, bv: bool, r1: float, r2: float, r3: float, r4: float,
    bb1: float, bb2: float, bb3: float, bb4: float,
    bi1: float, bi2: float, bi3: float, bi4: float,
    bs1: float, bs2: float, bs3: float, bs4: float,
    be1: float, be2: float, be3: float, be4: float,
    wv: bool,
    wi1: float, wi2: float, wi3: float, wi4: float,
    ws1: float, ws2: float, ws3: float, ws4: float,
    we1: float, we2: float, we3: float, we4: float,
    hdg: float, pitch: float, roll: float, depth: float, temp: float, sal: float, ss: float, alt: float,
    tsb: float, de: float, dn: float, du: float,
) -> DvlSample:
    return _new_dvl(
        t, utc, ens, bv, (r1, r2, r3, r4), (bb1, bb2, bb3, bb4), (bi1, bi2, bi3, bi4), (bs1, bs2, bs3, bs4),
        (be1, be2, be3, be4), wv, (wi1, wi2, wi3, wi4), (ws1, ws2, ws3, ws4), (we1, we2, we3, we4),
        "earth", (), hdg, pitch, roll, depth, temp, sal, ss, NAN, alt, tsb, (de, dn, du),
    )


class DvlSensor(Sensor[DvlConfig, DvlSample]):
    """Ensembles with beam ranges, bottom and water track in all four frames, altitude and distance made good."""

    kind: ClassVar[str] = "dvl"

    def __init__(self, name: str, config: DvlConfig, rng: np.random.Generator) -> None:
        super().__init__(name, config, rng)
        self._b_inst = beams_instrument(config.beam_angle_deg)
        self._b2i = beam_to_instrument(config.beam_angle_deg)
        self._body_inst = config.body_from_instrument()
        self._ship_inst = config.ship_from_instrument()
        self._ensemble = 0
        self._lever = np.asarray(config.offset_body_m, dtype=float)
        self._cfg = np.array([
            config.min_range_m, config.max_range_m, config.velocity_std_m_s, config.velocity_bias_m_s,
            config.velocity_resolution_m_s, config.water_velocity_std_m_s,
        ])
        self._water_mode = WATER_TRACK_MODES.index(config.water_track)  # must match dvl_solve's codes
        self._book = np.zeros(7)  # distance made good and last-bottom state (see dvl_bookkeeping)

    def beam_directions_ned(self, att: FloatArray) -> FloatArray:
        """Unit beam directions [m, 4, 3] in NED for attitudes [m, 3]."""
        r = rotation_body_to_ned(att) @ self._body_inst  # NED from instrument, [m, 3, 3]
        return np.einsum("mij,bj->mbi", r, self._b_inst)

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[DvlSample]:
        from sim_core.sensors import _kernels as k

        c, g = self.config, self.rng
        m = t_ns.shape[0]
        if m == 0:
            return SampleBatch.empty(view.vehicle, self.name, _dvl, 48)
        origins, dirs = k.dvl_beams(view.eta, rows, self._body_inst, self._b_inst, self._lever)
        ranges = raycast_many(view.seabed, origins, dirs, c.max_range_m, view.seabed_grid).reshape(m, 4)
        noise = g.standard_normal((3, m, 4))
        ranges = ranges + c.range_std_m * noise[0]
        if c.range_resolution_m > 0:
            ranges = np.rint(ranges / c.range_resolution_m) * c.range_resolution_m  # = np.round, cheaper
        out, bottom, water = k.dvl_solve(
            view.eta, view.nu, view.current_ned, rows, ranges, dirs, noise[1], noise[2], self._body_inst,
            self._b_inst, self._b2i, self._ship_inst, self._lever, self._cfg, self._water_mode,
        )
        dmg, tsb = k.dvl_bookkeeping(t_ns, bottom, out[16:19], self._book)
        ens = self._ensemble + 1 + np.arange(m)
        self._ensemble += m
        eta = view.eta[rows]
        cols = [
            t_ns, t_ns + view.utc0_ns, ens, bottom, *out[0:20], water, *out[20:32],
            np.mod(np.degrees(eta[:, 5]), 360.0), np.degrees(eta[:, 4]), np.degrees(eta[:, 3]), eta[:, 2],
            np.full(m, c.temperature_c), np.full(m, c.salinity_psu), np.full(m, c.sound_speed_m_s), out[32], tsb, *dmg,
        ]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, _dvl)
