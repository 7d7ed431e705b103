"""Plot helpers (matplotlib, imported lazily)."""
from __future__ import annotations

import numpy as np

from .grids import AxisymmetricGrid

LABELS = {
    "packing_fraction": r"$\phi$",
    "speed": r"$|v|$ [m/s]",
    "contact_pressure": r"$p_c$ [Pa]",
    "shear_rate_magnitude": r"$\dot\gamma$ [1/s]",
    "density": r"$\rho$ [kg/m$^3$]",
}


def _scalar(fields, name, component=None):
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
    return np.where(fields.mask, a, np.nan)


def plot_field(fields, name, ax=None, component=None, mirror=True, vmin=None, vmax=None, cmap="viridis",
               colorbar=True):
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    a = _scalar(fields, name, component)
    g = fields.grid
    if isinstance(g, AxisymmetricGrid):
        r_edges = np.arange(g.shape[0] + 1) * g.dr
        z_edges = g.z_lower + np.arange(g.shape[1] + 1) * g.dz
        if mirror:
            x_edges = np.concatenate([-r_edges[::-1], r_edges[1:]])
            data = np.concatenate([a[::-1], a], axis=0)
        else:
            x_edges, data = r_edges, a
        m = ax.pcolormesh(x_edges, z_edges, data.T, vmin=vmin, vmax=vmax, cmap=cmap, shading="flat",
                          rasterized=True)
        ax.set_xlabel("x [m]" if mirror else "r [m]")
    else:
        x, y, z = g.coords
        j = len(y) // 2
        m = ax.pcolormesh(x, z, a[:, j, :].T, vmin=vmin, vmax=vmax, cmap=cmap, shading="nearest")
        ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal")
    if colorbar:
        plt.colorbar(m, ax=ax, label=LABELS.get(name, name))
    return m


def figure7(snapshots, titles=None, path=None, rows=("packing_fraction", "speed", "contact_pressure",
                                                      "shear_rate_magnitude")):
    """The paper's figure-7 layout: rows phi, |v|, p_c, shear rate; one column per snapshot, shared
    colour scales per row."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    n = len(snapshots)
    fig, axes = plt.subplots(len(rows), n, figsize=(2.6 * n + 1.2, 3.0 * len(rows)), squeeze=False,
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
                              cmap="viridis" if name != "contact_pressure" else "magma")
            if ir == 0 and titles is not None:
                ax.set_title(titles[ic], fontsize=9)
            ax.xaxis.set_major_locator(MaxNLocator(nbins=3, symmetric=True))  # narrow panels: labels apart
            if ic:
                ax.set_ylabel("")
        fig.colorbar(mesh, ax=list(axes[ir]), label=LABELS.get(name, name), shrink=0.9)
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig
