"""PNG pictures of the section (head, flux, C) and of run histories, gathered on rank 0."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.tri as mtri  # noqa: E402
import numpy as np  # noqa: E402

from macro.domain import Domain  # noqa: E402
from macro.fem_import import dolfinx  # noqa: E402


def cell_samples(domain: Domain, values: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
    """Cell midpoints and per-cell values of the owned cells, gathered on rank 0 (None elsewhere)."""
    mesh = domain.mesh
    tdim = mesh.topology.dim
    n = mesh.topology.index_map(tdim).size_local
    mid = dolfinx.mesh.compute_midpoints(mesh, tdim, np.arange(n, dtype=np.int32))
    corners = mesh.geometry.x[mesh.geometry.dofmaps[0][:n]]  # (n, vertices per cell, 3)
    local = {"x": mid, "corners": corners} | {k: v[:n] for k, v in values.items()}
    parts = mesh.comm.gather(local, root=0)
    if mesh.comm.rank != 0:
        return None
    return {k: np.concatenate([p[k] for p in parts]) for k in local}


def section_picture(path: Path, samples: dict[str, np.ndarray], panels: list[tuple[str, str, str]],
                    flux_key: str | None, axisymmetric: bool, title: str) -> None:
    """One panel per (key, label, colormap) over the r-z section (3-D: the slice |y| < one cell size)."""
    x = samples["x"]
    if axisymmetric:  # exact cells: each triangle filled with its own value
        corners = samples["corners"]
        u, v = x[:, 0], x[:, 1]
        pts = corners[:, :, :2].reshape(-1, 2)
        tri = mtri.Triangulation(pts[:, 0], pts[:, 1], np.arange(len(pts)).reshape(-1, 3))
        keep = np.ones(len(x), bool)
        xlabel = "r [m]"
        shading = "flat"
    else:
        size = (np.ptp(x[:, 0]) * np.ptp(x[:, 1]) * np.ptp(x[:, 2]) / len(x)) ** (1 / 3)
        keep = np.abs(x[:, 1]) < size
        u, v = x[keep, 0], x[keep, 2]
        xlabel = "x [m] (slice y = 0)"
        tri = mtri.Triangulation(u, v)
        # drop triangles spanning the impervious bucket (no cells there): longer edges than the local spacing
        edges = np.array([np.hypot(*np.diff(np.c_[u[t], v[t]][[0, 1, 2, 0]], axis=0).T).max()
                          for t in tri.triangles])
        tri.set_mask(edges > 4.0 * np.median(edges))
        shading = "gouraud"
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 5.0), squeeze=False)
    for ax, (key, label, cmap) in zip(axes[0], panels):
        values = samples[key][keep]
        pc = ax.tripcolor(tri, facecolors=values, cmap=cmap) if shading == "flat" else \
            ax.tripcolor(tri, values, shading="gouraud", cmap=cmap)
        fig.colorbar(pc, ax=ax, label=label, shrink=0.85)
        ax.set_aspect("equal")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("z [m]")
        if flux_key is not None and key == panels[0][0]:
            q = samples[flux_key][keep]
            qz = q[:, 1] if axisymmetric else q[:, 2]
            mag = np.hypot(q[:, 0], qz)
            step = max(1, len(u) // 300)
            scale = np.where(mag > 0, np.sqrt(mag / max(mag.max(), 1e-300)) / np.maximum(mag, 1e-300), 0.0)
            ax.quiver(u[::step], v[::step], (q[:, 0] * scale)[::step], (qz * scale)[::step], color="w",
                      alpha=0.8, width=0.004)  # arrow length ~ sqrt(|q|): slow regions stay visible
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def history_plot(path: Path, columns: dict[str, np.ndarray], t_key: str, groups: list[tuple[str, list[str]]],
                 title: str) -> None:
    """Time histories: one axis per (ylabel, keys) group."""
    fig, axes = plt.subplots(len(groups), 1, figsize=(7.0, 2.6 * len(groups)), sharex=True, squeeze=False)
    t = columns[t_key]
    for ax, (ylabel, keys) in zip(axes[:, 0], groups):
        for k in keys:
            ax.plot(t, columns[k], label=k)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def profile_plot(path: Path, rows: list[list], title: str) -> None:
    """Sand content along each vertical: initial (dashed) and final (solid), as the seed's Fig. 2."""
    names = list(dict.fromkeys(r[1] for r in rows))
    times = sorted({r[0] for r in rows})
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for i, name in enumerate(names):
        color = f"C{i}"
        for t, style in ((times[0], "--"), (times[-1], "-")):
            sel = [r for r in rows if r[1] == name and r[0] == t]
            ax.plot([r[5] for r in sel], [r[3] for r in sel], style, color=color,
                    label=f"{name} (r = {sel[0][2]:.3f} m), t = {t:.3g} s" if sel else None)
    ax.set_xlabel("sand content s = dry mass of sand / dry mass of sample [-]")
    ax.set_ylabel("z [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
