"""Coarse-graining of DEM data into continuum fields (native core in cg._core)."""
