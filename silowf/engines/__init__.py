"""Engines that run silowf scenes: LIGGGHTS (subprocess), the reference spherocylinder step, LAMMPS."""
