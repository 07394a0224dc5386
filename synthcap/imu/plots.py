"""Diagnostic figures of a simulated take and of a sensor's Allan deviation (PNG, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from synthcap.imu.orientation_error import heading_tilt_error, world_orientation  # noqa: E402
from synthcap.imu.readings import ImuReadings  # noqa: E402


def plot_orientation_errors(readings: ImuReadings, path: str | Path, title: str = "") -> Path:
    """Plot heading and tilt error (estimate vs true orientation, degrees) per sensor over time,
    slips dotted, as a PNG.

    Args:
        readings: the simulated readings (their estimate in the IMU world is turned into the
            world by the true R_iw).
        path: the PNG written.
        title: the figure title; empty: a default.

    Returns:
        ``path``.
    """
    heading, tilt = heading_tilt_error(world_orientation(readings.orientation, readings.true_calibration.ref), readings.true_orientation)
    t = readings.times
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    colors = plt.cm.tab20(np.linspace(0, 1, len(readings.names)))
    for s, name in enumerate(readings.names):
        axes[0].plot(t, heading[:, s], color=colors[s], lw=0.9, label=name)
        axes[1].plot(t, tilt[:, s], color=colors[s], lw=0.9)
    for slip_sensor, slip_t in readings.slips:
        for ax in axes:
            ax.axvline(slip_t, color=colors[slip_sensor], ls=":", lw=0.8)
    axes[0].set_ylabel("heading error (deg)")
    axes[1].set_ylabel("tilt error (deg)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(ncol=7, fontsize=7, loc="upper left")
    fig.suptitle(title or "IMU orientation error (estimate vs truth); dotted: slips")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_allan(taus: np.ndarray, curves: dict[str, np.ndarray], path: str | Path, units: str, notes: str = "") -> Path:
    """Plot log-log Allan deviation curves, one per label, as a PNG.

    Args:
        taus: ``(M,)`` averaging times, seconds.
        curves: ``{label: (M,) Allan deviation}``.
        path: the PNG written.
        units: the deviation's units for the y label (e.g. ``"rad/s"``).
        notes: text (the read-off figures) printed in the corner.

    Returns:
        ``path``.
    """
    fig, ax = plt.subplots(figsize=(7, 5))
    for label, adev in curves.items():
        ax.loglog(taus, adev, label=label)
    ax.set_xlabel("averaging time tau (s)")
    ax.set_ylabel(f"Allan deviation ({units})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    if notes:
        ax.text(0.02, 0.02, notes, transform=ax.transAxes, fontsize=8, family="monospace", va="bottom")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
