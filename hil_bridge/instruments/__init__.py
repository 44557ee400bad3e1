"""Instruments: profiles (schema and validation), the byte stream each sends, and the port peer of a run.

* :mod:`~hil_bridge.instruments.profile`: ``device_profiles/instruments/*.toml`` validated into
  :class:`InstrumentProfile`;
* :mod:`~hil_bridge.instruments.stream`: :class:`InstrumentStream`, the messages due at each epoch;
* :mod:`~hil_bridge.instruments.port`: :class:`~hil_bridge.instruments.port.InstrumentPort`, a stream on
  its transport as a peer of the run loop (flow control, polls).
"""

from hil_bridge.instruments.profile import (
    BAUD_RATES,
    SENSOR_KINDS,
    CanLink,
    InstrumentProfile,
    InstrumentProfileError,
    MessageSpec,
    NetworkLink,
    SerialLink,
    load_instrument,
    profile_from_dict,
    sensor_config_class,
    shipped_instrument_paths,
    stream_bytes_per_s,
)
from hil_bridge.instruments.stream import Emitted, InstrumentStream

__all__ = [
    "BAUD_RATES",
    "SENSOR_KINDS",
    "CanLink",
    "Emitted",
    "InstrumentProfile",
    "InstrumentProfileError",
    "InstrumentStream",
    "MessageSpec",
    "NetworkLink",
    "SerialLink",
    "load_instrument",
    "profile_from_dict",
    "sensor_config_class",
    "shipped_instrument_paths",
    "stream_bytes_per_s",
]
