"""The run loop and its peers: :mod:`~hil_bridge.run.peer` (the extension point), :mod:`~hil_bridge.run.loop`
(the loop), :mod:`~hil_bridge.run.build` (a rig into a source and peers), :mod:`~hil_bridge.run.registry`."""
