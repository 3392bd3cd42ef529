"""Bridges to the robotics ecosystem (each behind an extra): MuJoCo (``sim``)."""
