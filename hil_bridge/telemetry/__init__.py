"""Live telemetry of a run: zenoh (:mod:`.zenoh_peer`) and the Foxglove live view (:mod:`.foxglove_view`)."""
