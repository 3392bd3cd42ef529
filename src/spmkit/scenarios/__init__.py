"""Bundled scenario files (the paper's example)."""

__all__: list[str] = []
