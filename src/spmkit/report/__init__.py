"""Figures and reports (matplotlib, safe under MPLBACKEND=Agg)."""

__all__: list[str] = []
