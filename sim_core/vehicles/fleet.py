"""Many gliders stepped in one compiled call: the fleet kernel of Monte-Carlo campaigns.

::

    from sim_core.vehicles import build_vehicle
    from sim_core.vehicles.fleet import Fleet

    fleet = Fleet([build_vehicle("slocum-g2", initial=ini_k) for ini_k in inits])
    fleet.set_setpoints(k, ActuatorSetpoints(pump_cc=-200.0))    # or fleet.SP[:, 0] = ... for all
    fleet.set_environment(k, current_k)                           # per glider (each run's own current)
    fleet.advance(600)                                            # every glider 600 steps, one call
    fleet.advance([20, 20, 0, 7], [traj0, traj1, None, traj3])    # steps per glider, rows recorded
    fleet.vehicles[k].eta                                         # glider k, as a Glider6DOF

The fleet holds every glider's state, actuators, setpoints, parameters and limits in arrays
(``X`` [N, 12], ``ACT`` [N, 6], ``SP`` [N, 4], ``P`` [N, n_params], ...) and the
:class:`~sim_core.vehicles.glider.GliderBase` objects it was built from keep working on VIEWS of
those rows: everything a single glider does in Python around its kernel (the current's impulse on a
change, the start in the water's frame, setpoints, direct mode, ``set_environment`` and ``set_water``
called on the glider itself, as a :class:`~sim_core.world.World` does) is the same code on the same
numbers. :meth:`Fleet.advance` reads each glider's current, seabed grid and water table as they are
at the call (packed into padded arrays, repacked only where they changed), then steps all of them
with :mod:`sim_core.vehicles._fleet_kernel` (one compiled loop over gliders calling the single-glider
kernel), so glider k of a fleet is bit-for-bit glider k stepped alone, rows recorded included
(tests/sim_core/vehicles/test_fleet.py). The gliders may differ in everything but the step and the
parameter layout: mode (6-DOF or kinematic), parameters (``VehicleProfile.with_params``: a
campaign's vehicle uncertainty), state, time, setpoints, current, seabed and water; each call may
step each glider its own number of steps (0: left alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from sim_core.errors import SimCoreError
from sim_core.fields import CurrentProfile, SeabedGrid
from sim_core.vehicles.base import ActuatorSetpoints, Trajectory
from sim_core.vehicles.glider import GliderBase

__all__ = ["Fleet"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def _fleet_kernels() -> ModuleType:
    from sim_core.vehicles import _fleet_kernel as k  # numba: imported on first use only

    return k


class Fleet:
    """N gliders of one step, stepped together (see the module docstring).

    ``parallel``: threads over gliders (numba ``prange``, as many as numba has: the machine's cores);
    False steps them one after the other in one compiled call (a few gliders in a process that is
    already one of several workers).
    """

    def __init__(self, vehicles: Sequence[GliderBase], *, parallel: bool = True) -> None:
        if not vehicles:
            raise SimCoreError("a fleet needs at least one glider")
        v0 = vehicles[0]
        for v in vehicles:
            if not isinstance(v, GliderBase):
                raise SimCoreError(f"a fleet steps gliders, not {type(v).__name__}")
            if v.dt_ns != v0.dt_ns:
                raise SimCoreError("a fleet's gliders must share the step")
            if v._P.shape != v0._P.shape:
                raise SimCoreError("a fleet's gliders must have parameter vectors of one layout")
        if len({id(v) for v in vehicles}) != len(vehicles):
            raise SimCoreError("a glider can be in a fleet only once")
        self.vehicles = list(vehicles)
        self.dt_ns = v0.dt_ns
        self._dt = v0.dt_s
        self.parallel = parallel
        n = len(vehicles)
        self.n = n
        self.X = np.stack([v._x for v in vehicles])
        self.ACT = np.stack([v._act for v in vehicles])
        self.SP = np.stack([v._sp for v in vehicles])
        self.ST = np.stack([v._st for v in vehicles])
        self.P = np.stack([v._P for v in vehicles])
        self.LIM = np.stack([v._lim for v in vehicles])
        for i, v in enumerate(vehicles):  # the gliders now live in the fleet's rows
            v._x = self.X[i]
            v._act = self.ACT[i]
            v._sp = self.SP[i]
            v._st = self.ST[i]
            v._P = self.P[i]
            v._lim = self.LIM[i]
        self.KIN = np.array([v.mode == "kinematic" for v in vehicles], dtype=np.bool_)
        self.T = np.array([v.t_ns for v in vehicles], dtype=np.int64)
        self._T1 = np.zeros(n, dtype=np.int64)
        # the environment as packed at the last call, and what it was packed from (identity)
        self._cur_src: list[tuple[FloatArray, ...] | None] = [None] * n
        self._cur = (np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 1)))
        self.KC = np.zeros(n, dtype=np.int64)
        self.OFF = np.zeros((n, 3))
        self._env_keys: list[tuple[Any, Any]] = []
        self._env_held: list[tuple[FloatArray, FloatArray]] = []
        self._env: tuple[Any, ...] = ()
        self._rec: tuple[Any, ...] = tuple(
            np.zeros((1, 1, *shape), dtype=dt) for shape, dt in
            (((), np.int64), ((6,), np.float64), ((6,), np.float64), ((6,), np.float64), ((3,), np.float64),
             ((5,), np.float64), ((), np.bool_))
        )
        self._trajs: list[Trajectory] = []
        self._trow: dict[int, int] = {}
        self._tviews: dict[int, FloatArray] = {}
        self._k = _fleet_kernels()

    @property
    def t_ns(self) -> int:
        """The fleet's time, when every glider is at the same time (else see ``T``, per glider)."""
        if np.any(self.T[0] != self.T):
            raise SimCoreError("the fleet's gliders are at different times: see Fleet.T")
        return int(self.T[0])

    @property
    def mode(self) -> str:
        """The gliders' mode, or ``mixed``."""
        return "kinematic" if self.KIN.all() else ("6dof" if not self.KIN.any() else "mixed")

    def __len__(self) -> int:
        return self.n

    # ---- inputs
    def set_setpoints(self, i: int, setpoints: ActuatorSetpoints) -> None:
        """Setpoints of glider i (rate-limited actuators), as :meth:`GliderBase.set_setpoints`."""
        self.vehicles[i].set_setpoints(setpoints)

    def set_environment(self, i: int, current: CurrentProfile) -> None:
        """The current of glider i from the next step on (with the 6-DOF impulse of a change); its
        seabed stays (see :meth:`set_seabed`)."""
        v = self.vehicles[i]
        geo, z = v._sb_geo, v._sb_z
        v.set_environment(current, None)
        v._sb_geo, v._sb_z = geo, z

    def set_seabed(self, seabed: SeabedGrid | None, i: int | None = None) -> None:
        """The seabed glider i (None: every glider of the fleet) flies over; one grid is packed once."""
        if seabed is None:
            geo, z = np.zeros(5), np.full((2, 2), np.nan)
        else:
            geo = np.array([seabed.north0_m, seabed.east0_m, seabed.dn_m, seabed.de_m, 1.0])
            z = seabed.depth_m
        for v in self.vehicles if i is None else [self.vehicles[i]]:
            v._sb_geo, v._sb_z = geo, z

    def set_water(self, water: object | None, i: int | None = None) -> None:
        """The water table glider i (None: every glider) flies in (see :meth:`GliderBase.set_water`)."""
        vs = self.vehicles if i is None else [self.vehicles[i]]
        vs[0].set_water(water)
        for v in vs[1:]:
            v._wc = vs[0]._wc  # one table, packed once

    # ---- packing
    def _pack_currents(self) -> None:
        for i, v in enumerate(self.vehicles):
            c = v._cur
            if c is self._cur_src[i]:
                continue
            k = c[0].shape[0]
            if k > self._cur[0].shape[1]:
                self._cur = tuple(np.pad(a, ((0, 0), (0, k - a.shape[1]))) for a in self._cur)  # type: ignore[assignment]
            for j in range(4):
                self._cur[j][i, :k] = c[j]
            self.KC[i] = k
            self.OFF[i] = c[4]
            self._cur_src[i] = c

    def _pack_environment(self) -> tuple[Any, ...]:
        """Water tables and seabed grids, one slot per distinct one (repacked when any glider's changed).

        A grid is keyed by its origin and spacing and the identity of its depth array (a glider given
        the same grid again gets a new ``_sb_geo`` array of the same numbers), no seabed and no water
        table by themselves (the kernel reads nothing of them)."""
        keys: list[tuple[Any, Any]] = []
        for v in self.vehicles:
            geo = v._sb_geo
            wk = id(v._wc) if v._wc.shape[0] else None
            gk = (tuple(geo.tolist()), id(v._sb_z)) if geo[4] != 0.0 else None
            keys.append((wk, gk))
        if self._env and keys == self._env_keys:
            return self._env
        wslot: dict[Any, int] = {}
        gslot: dict[Any, int] = {}
        wcs: list[FloatArray] = []
        grids: list[tuple[FloatArray, FloatArray]] = []
        WI = np.zeros(self.n, dtype=np.int64)
        GI = np.zeros(self.n, dtype=np.int64)
        for i, (v, (wk, gk)) in enumerate(zip(self.vehicles, keys, strict=True)):
            if wk not in wslot:
                wslot[wk] = len(wcs)
                wcs.append(v._wc)
            WI[i] = wslot[wk]
            if gk not in gslot:
                gslot[gk] = len(grids)
                grids.append((v._sb_geo, v._sb_z))
            GI[i] = gslot[gk]
        kw = max(1, *(w.shape[0] for w in wcs))
        WC = np.zeros((len(wcs), kw, 3))
        KW = np.zeros(len(wcs), dtype=np.int64)
        for j, w in enumerate(wcs):
            WC[j, : w.shape[0]] = w
            KW[j] = w.shape[0]
        SBG = np.zeros((len(grids), 5))
        SBZ = np.full((len(grids), max(z.size for _, z in grids)), np.nan)
        SBN = np.zeros((len(grids), 2), dtype=np.int64)
        for j, (geo, z) in enumerate(grids):
            SBG[j] = geo
            SBZ[j, : z.size] = z.ravel()
            SBN[j] = z.shape
        # the arrays the keys name stay referenced here, so their ids are not reused while compared
        self._env_held = [(v._wc, v._sb_z) for v in self.vehicles]
        self._env_keys = keys
        self._env = (WC, KW, WI, SBG, SBZ, SBN, GI)
        return self._env

    _TRAJ = ("t_ns", "eta", "nu", "nu_dot", "current_ned", "actuators", "contact")

    def _adopt(self, new: list[Trajectory]) -> None:
        """Move trajectories into the fleet's record arrays (as the gliders into its state arrays): the
        kernel then writes their rows in place. Their contents are copied; they keep their capacity."""
        trs = [t for t in self._trajs if t.eta is self._tviews[id(t)]] + new
        cap = max(t.capacity for t in trs)
        r = len(trs)
        bufs = (
            np.zeros((r, cap), dtype=np.int64), np.zeros((r, cap, 6)), np.zeros((r, cap, 6)), np.zeros((r, cap, 6)),
            np.zeros((r, cap, 3)), np.zeros((r, cap, 5)), np.zeros((r, cap), dtype=np.bool_),
        )
        for row, t in enumerate(trs):
            c = t.capacity
            for name, buf in zip(self._TRAJ, bufs, strict=True):
                buf[row, :c] = getattr(t, name)
                setattr(t, name, buf[row, :c])
        self._rec = bufs
        self._trajs = trs
        self._trow = {id(t): row for row, t in enumerate(trs)}
        self._tviews = {id(t): t.eta for t in trs}

    # ---- stepping
    def advance(self, n_steps: int | Sequence[int] | IntArray, out: Sequence[Trajectory | None] | None = None) -> None:
        """Glider i ``n_steps[i]`` steps (one number: every glider), all in one compiled call; with
        ``out``, glider i's rows go to ``out[i]`` from its ``length`` on, as :meth:`GliderBase.advance`.

        A trajectory given here moves into the fleet's record arrays (its arrays become views of them,
        its contents kept), so the rows are written in place: give the same trajectories again (a
        World's, block after block) and nothing is copied."""
        n = self.n
        nst = np.zeros(n, dtype=np.int64)
        nst[:] = n_steps
        if nst.min() < 0:
            raise SimCoreError(f"n_steps must be >= 0, got {nst.min()}")
        if out is not None and len(out) != n:
            raise SimCoreError(f"out: one trajectory (or None) per glider, {n}, got {len(out)}")
        rrow = np.full(n, -1, dtype=np.int64)
        l0 = np.zeros(n, dtype=np.int64)
        direct = np.zeros(n, dtype=np.bool_)
        recorded: list[tuple[int, Trajectory]] = []
        new: list[Trajectory] = []
        steps = nst.tolist()
        for i, v in enumerate(self.vehicles):
            k = steps[i]
            if k == 0:
                continue
            tr = out[i] if out is not None else None
            if tr is not None:
                if tr.length + k > tr.capacity:
                    raise SimCoreError(f"trajectory full: {k} steps from row {tr.length} exceed its "
                                       f"capacity {tr.capacity}")
                recorded.append((i, tr))
                if self._tviews.get(id(tr)) is not tr.eta:
                    new.append(tr)
            if v._nu_in_water:
                v._carry_with_the_water()
            v._fresh = False
            direct[i] = v._direct
        if not any(steps):
            return
        if new:
            self._adopt(new)
        for i, tr in recorded:
            rrow[i] = self._trow[id(tr)]
            l0[i] = tr.length
        self._pack_currents()
        WC, KW, WI, SBG, SBZ, SBN, GI = self._pack_environment()
        run = self._k.fleet_parallel if self.parallel else self._k.fleet_serial
        cd, cn, ce, cv = self._cur
        run(
            nst, self.KIN, self.X, self.ACT, self.SP, self.LIM, direct, self.P, cd, cn, ce, cv, self.KC, self.OFF,
            WC, KW, WI, SBG, SBZ, SBN, GI, self._dt, self.dt_ns, self.T, self.ST, rrow, l0, *self._rec, self._T1,
        )
        self.T[:] = self._T1
        for v, t in zip(self.vehicles, self._T1.tolist(), strict=True):
            v._t_ns = t
        for i, tr in recorded:
            tr.length += steps[i]
