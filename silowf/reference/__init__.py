"""Reference spherocylinder DEM step (native core in silowf.reference._refstep)."""
