"""Compiled fleet loop: many gliders stepped in one call (numba, lazy import).

Each glider is stepped by the SAME compiled single-glider kernel
(:func:`sim_core.vehicles._kernels.run_6dof` / :func:`~sim_core.vehicles._kernels.run_kinematic`) on its
own rows of the fleet's arrays, so every glider's numbers are bit-for-bit those of a
:class:`~sim_core.vehicles.glider.Glider6DOF` stepped alone (fastmath off in both; the loop over gliders
only distributes whole gliders over the threads, it never splits or reorders one glider's arithmetic).
The single-glider kernels are shared as they are; only the loop is compiled twice, with ``parallel=True``
(:func:`fleet_parallel`, a ``prange`` over gliders) and without (:func:`fleet_serial`, one thread: for
a handful of gliders in a process that already has its own parallelism, such as a dask worker).

Arrays (N gliders):

* per glider: ``NST`` int64[N] steps (0: left alone this call), ``KIN`` bool[N] (kinematic model, else
  6-DOF), ``X`` [N, 12], ``ACT`` [N, 6], ``SP`` [N, 4], ``ST`` [N, 4], ``P`` [N, n_params], ``LIM`` [N, 8],
  ``DIRECT`` bool[N], ``T0`` int64[N] (its time; ``T1`` receives the new one);
* the current, padded: ``CD``/``CN``/``CE``/``CV`` [N, kmax] of which glider i uses the first
  ``KC[i]`` columns, ``OFF`` [N, 3];
* the water tables and seabed grids, shared where gliders share them: ``WC`` [W, kmax, 3] with glider i
  on table ``WI[i]`` of ``KW[WI[i]]`` rows (0 rows: the profile's constant density), ``SBG`` [G, 5],
  ``SBZ`` [G, nmax * mmax] with glider i on grid ``GI[i]`` of ``SBN[GI[i]]`` = (rows, columns), stored
  row-major in its first rows x columns entries;
* the record: glider i writes its rows into row ``RROW[i]`` of ``O_T`` [R, n], ``O_ETA``/``O_NU``/``O_NUD``
  [R, n, 6], ``O_CUR`` [R, n, 3], ``O_ACT`` [R, n, 5], ``O_CON`` bool[R, n] from column ``L0[i]`` on when
  ``RROW[i] >= 0`` (the fleet's trajectories are views of these rows), and records nothing otherwise.

The loop itself is defined in :mod:`sim_core.vehicles._kernels`, beside the kernels it calls: numba's
cache is keyed on the source file of each compiled function only, so a loop cached from this file kept
the old single-glider kernel inlined after ``_kernels.py`` changed.

The views a glider is handed (``CD[i, :KC[i]]``, ``SBZ[g, :ni * nj]`` as [ni, nj], C-contiguous as its
own) hold exactly the values of its own arrays, so the kernel reads the same numbers as when the
glider is stepped alone.
"""

from __future__ import annotations

from sim_core.vehicles._kernels import fleet_parallel, fleet_serial

__all__ = ["fleet_parallel", "fleet_serial"]
