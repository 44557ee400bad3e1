"""Calibrating the glider model against real Slocum dive records (I/O, fitting, reports).

* :mod:`hil_bridge.calibrate.records`: read ``.dbd``/``.ebd`` (``.sbd``/``.tbd``) files with
  dbdreader into a :class:`DiveRecord` (SI units, the simulator's sign conventions), in-situ density
  from the CTD with gsw; measured vertical speed.
* :mod:`hil_bridge.calibrate.replay`: drive the model with a record's actuators (pure computation on
  arrays; re-initialised from the measurement at most once per dive or climb).
* :mod:`hil_bridge.calibrate.fit`: the parameter fit (scipy least squares, bounded).
* :mod:`hil_bridge.calibrate.report`: the profile TOML with provenance, fit statistics, plots.
"""
