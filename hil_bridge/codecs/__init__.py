"""Byte-exact instrument codecs: pure encoders ``encode(sample, options) -> bytes`` and push parsers.

A codec never owns a file or a port. Parsers derive from :class:`hil_bridge.codecs.base.PushParser`:
fed arbitrary chunks, they yield typed messages, resynchronise after garbage and count what they drop.
"""
