"""Constants and helpers of the reference-engine tests (imported by name: a conftest is not a module to import)."""

import numpy as np

D = 2.4e-3  # grain diameter, m
RHO = 1120.0  # grain density, kg/m³


def rot(axis, angle):
    """Rotation matrix about a unit axis (angle in rad)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
