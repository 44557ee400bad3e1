"""Data only: vehicle, instrument, flight-computer and rig profiles (TOML), DEMs, DBC files.

A package so that installed copies find their data beside the code; nothing here is executed.
"""
