"""Bundled scenario files (the paper's example)."""
