"""The ocean around the vehicles: currents, tides, tiled bathymetry, geodesy, seawater, declination.

Every model here is pure (no wall clock, no hidden files, seeded RNGs) and produces the plain data
the integrator evaluates itself (:mod:`sim_core.fields`). Time is the simulation clock in integer
nanoseconds since the start of the run; anything tied to the calendar (tides) takes the run's UTC
start time as an input.

Public API (one line each; details in each module):

* :mod:`~sim_core.environment.geodesy`: ``LocalFrame(lat0_deg, lon0_deg, h0_m)`` with
  ``to_ned(lat, lon, h)`` / ``to_geodetic(n, e, d)`` (vectorised, arrays in, arrays out) and
  ``ned_of`` / ``geodetic_of`` (scalar tuples). WGS84 topocentric (pyproj), never Web-Mercator.
* :mod:`~sim_core.environment.currents`: ``StratifiedProfile`` (depth table, ``read_current_csv``),
  ``TimeVaryingProfile`` (richer time-varying format, ``read_current_series``), ``GaussMarkov``
  (seeded first-order noise), ``CurrentModel`` combining table + tide + noise + overrides:
  ``profile_at(t_ns) -> CurrentProfile`` (cheap per block), ``velocity_at(t_ns, depth_m)``,
  ``set_profile``, ``add_window``.
* :mod:`~sim_core.environment.tides`: ``PredictionsTide`` (flood/ebb/slack events file) and
  ``HarmonicTide`` (constituents with nodal corrections); both ``velocity_ne(t_ns) -> (n, e)`` and
  ``velocity_ne_many(t_ns_array) -> (n[], e[])``.
* :mod:`~sim_core.environment.bathymetry`: ``TileGrid``, ``TileSource`` (protocol),
  ``ArrayTileSource``, ``TiledBathymetry`` (a :class:`sim_core.fields.Seabed`): ``depth``,
  ``depth_many``, ``raycast``, ``raycast_many`` (batched beams), ``local_grid``; LRU tile cache.
* :mod:`~sim_core.environment.seawater`: TEOS-10 through gsw: ``pressure_dbar``,
  ``depth_from_pressure``, ``WaterColumn`` (temperature/salinity vs depth) with ``density``,
  ``sound_speed``, ``conductivity``.
* :mod:`~sim_core.environment.magnetic`: ``FixedDeclination``, ``DipoleDeclination``,
  ``magnetic_heading_deg``.
* :mod:`~sim_core.environment.profile`: ``load_environment(path) -> EnvironmentProfile`` (one TOML
  naming all of the above; ``device_profiles/environments/conception_bay.toml`` is the default
  mission's) with ``frame()``, ``current_model(rng)``, ``tide_model()``, ``water_column()``,
  ``declination()`` and a ``seabed`` spec that ``hil_bridge.environment.dem.open_profile_seabed`` opens.

File formats that are not plain tables (GeoTIFF / GEBCO NetCDF DEMs, tile directories) are read in
:mod:`hil_bridge.environment.dem`, which produces a :class:`~sim_core.environment.bathymetry.TileSource`.
"""

__all__: list[str] = []
