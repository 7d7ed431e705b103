"""silowf: reproducible DEM studies of silo discharge (SI units throughout)."""

__version__ = "0.1.0"
