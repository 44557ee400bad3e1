"""Environment I/O: seabed DEMs (GEBCO NetCDF, GeoTIFF, tile folders) read into the pure models of
:mod:`sim_core.environment`."""
"""Environment data files that are not DEMs: ocean-model output (:mod:`.ocean_model`)."""
