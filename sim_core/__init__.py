"""Pure, deterministic simulation of hybrid underwater gliders and the ocean around them.

Nothing in this package touches the outside world: no sockets, no files opened behind the caller's
back, no wall clock and no global random state. Time is the simulation clock, an integer count of
nanoseconds (see :mod:`sim_core.clock`); every stochastic model takes a seeded
``numpy.random.Generator``.

Conventions, stated once for the whole package:

* Inertial frame: local NED (x north, y east, z down, metres) tangent at a rig's origin.
* Body frame: origin at the centre of buoyancy, x tail-to-nose, y starboard, z down.
* Euler angles zyx: roll phi, pitch theta (positive nose-UP in the z-down body frame, Fossen), yaw psi
  (true heading, clockwise from north). Radians inside ``sim_core``; degrees only in sample fields
  whose name ends in ``_deg``.
* Angle of attack alpha = atan2(w_r, u_r) on the velocity relative to the water: a dive whose flight
  path is steeper than the pitch has alpha > 0.
* Pumped volume is positive when the glider is made MORE buoyant (oil or water pushed out), as Slocum's
  ``m_de_oil_vol``.
"""

__all__: list[str] = []
