"""Slocum glider flight software as it is flown: mission files, the layered-control interpreter, the
extctl backseat link and the pilot's console (issue 11).

* :mod:`.mission`: ``.mi``/``.ma`` parser for files as they are written in the field.
* :mod:`.variables`: the ``m_``/``c_``/``u_``/``x_`` variable store and the ``1000000+k`` indirection.
* :mod:`.enums`: the start_when/stop_when table, per firmware generation.
* :mod:`.behaviors`, :mod:`.interpreter`: the behaviours and the 4 s layered-control cycle.
* :mod:`.harness`: a mission flown against the sim_core glider directly (tests, the comparison tool).
* :mod:`.extctl_glider`: the glider (science-computer proglet) side of extctl.
* :mod:`.console`: the GliderDOS-like console.
* :mod:`.peer`: the in-process flight computer of link kind ``slocum``.
"""
