"""Monte-Carlo campaigns of whole missions on dask.distributed (``hil-bridge campaign SPEC.toml``)."""
