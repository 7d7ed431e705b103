"""Plot helpers (matplotlib, imported lazily), drawn under silowf's style (:mod:`silowf.styles`).

The shear rate is shown only where the packing is dense (φ ≥ :data:`DILUTE_PHI`): at the free surface and in
the falling stream the kernel averages a few fast grains, and their velocity gradient is not a shear rate
of the packing (hot pixels). Lengths are in metres or, given ``d_star_m``, in units of d*.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from .grids import AxisymmetricGrid

LABELS = {
    "packing_fraction": r"$\phi$",
    "speed": r"$|v|$ (m s$^{-1}$)",
    "contact_pressure": r"$p_c$ (Pa)",
    "shear_rate_magnitude": r"$\dot\gamma$ (s$^{-1}$)",
    "density": r"$\rho$ (kg m$^{-3}$)",
}
#: packing fraction below which the shear rate is masked (the granular volume of the stagnant-zone measure)
DILUTE_PHI = 0.3
#: fields masked where the packing is dilute
DENSE_ONLY = ("shear_rate_magnitude",)


def _scalar(fields, name, component=None, dilute_phi=DILUTE_PHI):
    if name == "speed":
        a = fields.speed
    else:
        a = getattr(fields, name)
    if a is None:
        raise ValueError(f"field {name!r} is not available")
    if component is not None:
        a = a[(Ellipsis,) + tuple(np.atleast_1d(component))]
    if a.ndim > len(fields.grid.shape):
        a = np.linalg.norm(a.reshape(a.shape[:len(fields.grid.shape)] + (-1,)), axis=-1)
    keep = fields.mask
    if name in DENSE_ONLY and fields.packing_fraction is not None:
        keep = keep & (fields.packing_fraction >= dilute_phi)
    return np.where(keep, a, np.nan)


def _length_label(axis: str, d_star_m: float | None) -> str:
    return f"${axis}/d^*$" if d_star_m else f"${axis}$ (m)"


def plot_field(fields, name, ax=None, component=None, mirror=True, vmin=None, vmax=None, cmap="viridis",
               colorbar=True, d_star_m: float | None = None):
    """One field on the (r, z) plane (mirrored to x) or the y-midplane; lengths in d* with ``d_star_m``."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    a = _scalar(fields, name, component)
    g = fields.grid
    unit = d_star_m or 1.0
    if isinstance(g, AxisymmetricGrid):
        r_edges = np.arange(g.shape[0] + 1) * g.dr / unit
        z_edges = (g.z_lower + np.arange(g.shape[1] + 1) * g.dz) / unit
        if mirror:
            x_edges = np.concatenate([-r_edges[::-1], r_edges[1:]])
            data = np.concatenate([a[::-1], a], axis=0)
        else:
            x_edges, data = r_edges, a
        m = ax.pcolormesh(x_edges, z_edges, data.T, vmin=vmin, vmax=vmax, cmap=cmap, shading="flat",
                          rasterized=True)
        ax.set_xlabel(_length_label("x" if mirror else "r", d_star_m))
    else:
        x, y, z = g.coords
        j = len(y) // 2
        m = ax.pcolormesh(x / unit, z / unit, a[:, j, :].T, vmin=vmin, vmax=vmax, cmap=cmap, shading="nearest",
                          rasterized=True)
        ax.set_xlabel(_length_label("x", d_star_m))
    ax.set_ylabel(_length_label("z", d_star_m))
    ax.set_aspect("equal")
    ax.grid(False)
    if colorbar:
        plt.colorbar(m, ax=ax, label=LABELS.get(name, name))
    return m


def figure7(snapshots, titles=None, path=None, rows=("packing_fraction", "speed", "contact_pressure",
                                                      "shear_rate_magnitude"), d_star_m: float | None = None,
            suptitle: str | None = None, formats=("png",)):
    """The paper's figure-7 layout: rows phi, |v|, p_c, shear rate (masked where φ < :data:`DILUTE_PHI`);
    one column per snapshot, shared colour scales per row. ``path`` (``fields_rz.png`` or a name without
    suffix): written in each of ``formats``; lengths in d* with ``d_star_m``; ``suptitle``: e.g. the run."""
    from matplotlib.ticker import MaxNLocator

    from silowf import styles

    plt = styles.pyplot()
    with styles.style():
        fig = _figure7(plt, MaxNLocator, snapshots, titles, rows, d_star_m, suptitle)
        if path is None:
            return fig
        base = Path(path)
        base = base.with_suffix("") if base.suffix.lstrip(".") in styles.FORMATS else base
        styles.save(fig, base, formats)
    return fig


def _figure7(plt, MaxNLocator, snapshots, titles, rows, d_star_m, suptitle):
    n = len(snapshots)
    fig, axes = plt.subplots(len(rows), n, figsize=(2.4 * n + 1.4, 2.9 * len(rows)), squeeze=False,
                             constrained_layout=True)
    for ir, name in enumerate(rows):
        vals = [_scalar(f, name) for f in snapshots]
        fin = np.concatenate([v[np.isfinite(v)].ravel() for v in vals] + [np.zeros(1)])
        vmin = float(np.min(fin))
        vmax = float(np.percentile(fin, 99.5)) if fin.size > 1 else 1.0
        if vmax <= vmin:
            vmax = vmin + 1.0
        mesh = None
        for ic, f in enumerate(snapshots):
            ax = axes[ir, ic]
            mesh = plot_field(f, name, ax=ax, vmin=vmin, vmax=vmax, colorbar=False,
                              cmap="viridis" if name != "contact_pressure" else "magma", d_star_m=d_star_m)
            if ir == 0 and titles is not None:
                ax.set_title(textwrap.fill(titles[ic], 26))  # narrow columns: titles apart
            if name in DENSE_ONLY and not np.isfinite(vals[ic]).any():
                ax.text(0.5, 0.5, rf"$\phi < {DILUTE_PHI:g}$ everywhere", ha="center", va="center",
                        transform=ax.transAxes)
            ax.xaxis.set_major_locator(MaxNLocator(nbins=3, symmetric=True))  # narrow panels: labels apart
            if ic:
                ax.set_ylabel("")
        label = LABELS.get(name, name) + (rf" ($\phi \geq {DILUTE_PHI:g}$)" if name in DENSE_ONLY else "")
        fig.colorbar(mesh, ax=list(axes[ir]), label=label, shrink=0.9)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


def _snapshot_title(name: str, attrs) -> str:
    t = attrs.get("time_s")
    when = f"$t$ = {float(t):.3g} s" if t is not None else name
    if "bed_height_fraction_shown" not in attrs:
        return when
    shown = f"{100 * float(attrs['bed_height_fraction_shown']):.0f} % bed"
    if not bool(attrs.get("bed_height_fraction_reached", True)):
        shown += f" ({100 * float(attrs['bed_height_fraction']):.0f} % not reached)"
    return f"{shown}, {when}"


def plot_fields_file(h5_path, out, d_star_m: float | None = None, suptitle: str | None = None,
                     formats=("png",)) -> list[Path]:
    """:func:`figure7` of the snapshots of a ``fields.h5`` written by ``silowf fields`` (in its order),
    each titled by its bed height and time; ``out``: the figure's name (suffix optional). Returns the files."""
    import h5py

    from silowf import styles

    from .fields import Fields

    with h5py.File(h5_path, "r") as h5:
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in h5.attrs["snapshots"]]
        snaps = [Fields.from_hdf5(h5[f"snapshots/{n}"]) for n in names]
        titles = [_snapshot_title(n, h5[f"snapshots/{n}"].attrs) for n in names]
    base = Path(out)
    base = base.with_suffix("") if base.suffix.lstrip(".") in styles.FORMATS else base
    figure7(snaps, titles=titles, path=base, d_star_m=d_star_m, suptitle=suptitle, formats=formats)
    return [base.with_name(f"{base.name}.{f}") for f in formats]
