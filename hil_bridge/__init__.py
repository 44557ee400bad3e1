"""Everything of the glider HIL bridge that touches the outside world.

Codecs (pure byte encoders and push parsers), transports (ptys, serial ports, CAN, UDP/TCP), the
scheduler that drives :mod:`sim_core` in real or accelerated time, flight-computer links, recording
and replay. This package imports :mod:`sim_core`; :mod:`sim_core` never imports it.
"""

__all__: list[str] = []
__version__ = "0.1.0"
