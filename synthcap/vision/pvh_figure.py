"""PNG of a PVH beside its views, for people to look at: the views' first channel (mattes),
the occupancy's maximum projections along world x, y and z, and horizontal slices.

Projections are drawn with world up (z) upwards and the ground plane seen from above
(x right, y up); the axis labels give metres relative to the grid centre.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from synthcap.vision.voxel_grid import VoxelGrid  # noqa: E402

SLICES = 6


def write_pvh_figure(
    path: str | Path, views: np.ndarray, occupancy: np.ndarray, grid: VoxelGrid, title: str = ""
) -> Path:
    """Write a PNG of the input views, the volume's three max projections and six z slices.

    Args:
        path: the PNG written.
        views: ``(V, H, W)`` mattes in [0, 1].
        occupancy: ``(X, Y, Z)`` in [0, 1], the shape of ``grid``.
        grid: the volume's grid (extents in metres, about the grid centre).
        title: the figure title; empty: the grid shape and view count.

    Returns:
        ``path``.

    Raises:
        ValueError: ``views`` is not ``(V, H, W)`` or ``occupancy`` not ``grid.shape``.
    """
    views, occupancy = np.asarray(views, dtype=np.float32), np.asarray(occupancy, dtype=np.float32)
    if views.ndim != 3 or occupancy.shape != grid.shape:
        raise ValueError(f"expected views (V, H, W) and occupancy {grid.shape}, got {views.shape} and {occupancy.shape}")
    V = len(views)
    cols = max(V, 3 + 1, SLICES)
    fig, axes = plt.subplots(3, cols, figsize=(2.2 * cols, 6.6), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for v in range(V):
        axes[0, v].imshow(views[v], cmap="gray", vmin=0, vmax=1)
        axes[0, v].set_title(f"view {v + 1}", fontsize=8)
    half = np.asarray(grid.size) / 2
    extents = {
        "max over x (y right, z up)": (occupancy.max(0).T, [-half[1], half[1], -half[2], half[2]]),
        "max over y (x right, z up)": (occupancy.max(1).T, [-half[0], half[0], -half[2], half[2]]),
        "max over z (x right, y up)": (occupancy.max(2).T, [-half[0], half[0], -half[1], half[1]]),
    }
    for ax, (name, (image, extent)) in zip(axes[1], extents.items()):
        ax.axis("on")
        ax.imshow(image, origin="lower", extent=extent, cmap="magma", vmin=0, vmax=1)
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=6)
    nz = grid.shape[2]
    for ax, k in zip(axes[2], np.linspace(0, nz - 1, SLICES).round().astype(int)):
        ax.imshow(occupancy[:, :, k].T, origin="lower", cmap="magma", vmin=0, vmax=1)
        height = (k + 0.5) * grid.voxel_size[2] - half[2]
        ax.set_title(f"slice z = {height:+.2f} m", fontsize=8)
    fig.suptitle(title or f"PVH {grid.shape[0]}x{grid.shape[1]}x{grid.shape[2]}, {V} views", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
