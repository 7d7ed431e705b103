"""Coarse-graining of DEM data into continuum fields (native C++ core in ``cg._core``).

Quick start::

    import cg
    grid = cg.AxisymmetricGrid(r_max=0.072, z_lower=0.0, z_upper=0.3, shape=(40, 160))
    kernel = cg.Kernel("gaussian", width=L / 4, cutoff_ratio=4.0)
    fields = cg.CoarseGraining(grid, kernel).compute(pos, vel, mass, volume, orientations=axis,
                                                     contacts=cg.Contacts(i, j, force, contact_point))
    fields.packing_fraction, fields.contact_pressure, fields.to_hdf5("fields.h5")

See docs/cg.md for conventions (cell-centred grids, compressive-positive stress, kernels).
"""
from ._core import isa as kernel_isa  # kernel path taken: 'avx512', 'avx2' or 'baseline' (SILOWF_CG_ISA forces one)
from .compute import CoarseGraining, Contacts, WallContacts
from .fields import Fields, write_xdmf
from .grids import AxisymmetricGrid, CartesianGrid
from .kernels import KERNEL_TYPES, Kernel
from .regions import orifice_region_average, time_average, region_average_cylinder

__all__ = [
    "AxisymmetricGrid", "CartesianGrid", "CoarseGraining", "Contacts", "Fields", "KERNEL_TYPES", "Kernel",
    "WallContacts", "kernel_isa", "orifice_region_average", "region_average_cylinder", "time_average", "write_xdmf",
]
