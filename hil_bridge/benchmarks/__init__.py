"""Benchmarks behind ``hil-bridge bench``: one module per area, each with ``run(quick: bool) -> dict``.

The dicts are merged into the single JSON object ``hil-bridge bench --json`` prints. Benchmarks measure
and print; tests never time things.
"""
