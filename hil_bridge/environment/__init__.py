"""Environment data files that are not DEMs: ocean-model output (:mod:`.ocean_model`)."""
