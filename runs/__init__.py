"""Sweep specs (TOML), shipped inside the wheel as ``lmpgran.presets``."""
