"""Figures and reports (matplotlib, safe under MPLBACKEND=Agg)."""
