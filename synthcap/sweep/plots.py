"""The sweep's PNG figures.

- :func:`plot_against_axis`: MPJPE (mm) against one axis, a line per reported row through the
  mean over the seeds and a band from the lowest to the highest seed; with two axes, one panel
  per value of the other axis. Numeric axes are drawn to scale, named ones (presets) as
  categories.
- :func:`plot_against_time`: MPJPE against the time since the IMUs' calibration (the take's
  frame / fps; the calibration T-pose ends at frame 0), a panel per row and a line per value
  of the first axis (mean over the seeds and the test takes, a 0.25 s moving mean): how drift
  grows over a take.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from synthcap.eval.plots import method_colour
from synthcap.sweep.spec import SweepSpec

SMOOTH_S = 0.25  # the time plot's moving mean (s): per-frame errors of detection rows jitter


def _pyplot():
    import matplotlib  # deferred: matplotlib is heavy

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    _pyplot().close(fig)
    return path


def _panels(plt, count: int, width: float = 5.0, height: float = 3.6):
    fig, axes = plt.subplots(1, count, figsize=(width * count + 1.5, height), dpi=100, squeeze=False)
    return fig, list(axes[0])


def _scale(panel, x: np.ndarray, numeric: bool) -> None:
    """A logarithmic x axis for positive values over more than two decades (symlog with a 0)."""
    positive = x[x > 0]
    if numeric and len(positive) > 1 and positive.max() / positive.min() > 100 and (x >= 0).all():
        if (x == 0).any():
            panel.set_xscale("symlog", linthresh=positive.min())
        else:
            panel.set_xscale("log")
        panel.minorticks_off()


def _smooth(curve: np.ndarray, window: int) -> np.ndarray:
    """A centred moving mean over ``window`` frames (NaN frames left out)."""
    window = min(window, len(curve))
    if window <= 1:
        return curve
    ok = np.isfinite(curve)
    kernel = np.ones(window)
    total = np.convolve(np.where(ok, curve, 0.0), kernel, "same")
    count = np.convolve(ok.astype(float), kernel, "same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)


def plot_against_axis(spec: SweepSpec, cells: Sequence[tuple[Any, dict]], index: int, path: str | Path) -> Path:
    """MPJPE (mm) of every row of ``spec`` against its axis ``index`` (a panel per value of the
    other axis; see the module doc), from ``cells`` (``(Cell, result)``), written as the PNG ``path``; returns it."""
    plt = _pyplot()
    this = spec.axes[index]
    other = spec.axes[1 - index] if len(spec.axes) > 1 else None
    fig, panels = _panels(plt, len(other.values) if other else 1)
    x = np.array(this.values, float) if this.axis.numeric else np.arange(len(this.values), dtype=float)
    for panel, fixed in zip(panels, other.values if other else (None,)):
        for k, row in enumerate(spec.rows):
            per_value = []
            for v in this.values:
                got = [r["rows"][row]["mpjpe_mm"] for c, r in cells if c.values[index] == v and row in r["rows"]
                       and (other is None or c.values[1 - index] == fixed) and r["rows"][row]["mpjpe_mm"] is not None]
                per_value.append(got or [np.nan])
            colour = np.array(method_colour(k)) / 255
            mean = np.array([np.mean(g) for g in per_value])
            panel.plot(x, mean, "o-", color=colour, lw=1.5, ms=4, label=row)
            if len(spec.seeds) > 1:
                panel.fill_between(x, [np.min(g) for g in per_value], [np.max(g) for g in per_value], color=colour,
                                   alpha=0.18, lw=0)
        _scale(panel, x, this.axis.numeric)
        panel.set_xticks(x, [this.axis.show(v) for v in this.values], rotation=30 if not this.axis.numeric else 0)
        panel.set_xlabel(this.axis.label)
        panel.set_ylabel("MPJPE (mm)")
        panel.set_ylim(bottom=0)
        panel.grid(alpha=0.3)
        if other is not None:
            panel.set_title(f"{other.axis.label} = {other.axis.show(fixed)}", fontsize=10)
    band = f"; band: seeds {', '.join(map(str, spec.seeds))} (min to max)" if len(spec.seeds) > 1 else ""
    fig.suptitle(f"{spec.name}: MPJPE against {this.axis.label}{band}", fontsize=10)
    panels[-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    fig.tight_layout()
    return _save(fig, path)


def plot_against_time(spec: SweepSpec, cells: Sequence[tuple[Any, dict]], path: str | Path) -> Path:
    """MPJPE (mm) against the time since calibration (s), a panel per row of ``spec`` and a line per
    first-axis value, from ``cells`` (``(Cell, result)``), written as the PNG ``path``; returns it."""
    plt = _pyplot()
    first = spec.axes[0]
    fig, panels = _panels(plt, len(spec.rows))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(first.values)))
    for panel, row in zip(panels, spec.rows):
        for colour, v in zip(colours, first.values):
            curves = [np.array([np.nan if e is None else e for e in r["rows"][row]["per_frame_mm"]], float)
                      for c, r in cells if c.values[0] == v and row in r["rows"]]
            if not curves:
                continue
            length = max(len(c) for c in curves)
            stack = np.full((len(curves), length), np.nan)
            for i, c in enumerate(curves):
                stack[i, : len(c)] = c
            fps = next(r["fps"] for c, r in cells if c.values[0] == v)
            with np.errstate(invalid="ignore"):
                mean = np.nanmean(stack, axis=0) if np.isfinite(stack).any() else stack[0]
            panel.plot(np.arange(length) / fps, _smooth(mean, int(round(fps * SMOOTH_S))), color=colour, lw=1.2,
                       label=f"{first.axis.label} = {first.axis.show(v)}")
        panel.set_title(row, fontsize=10)
        panel.set_xlabel("time since calibration (s)")
        panel.set_ylabel("MPJPE (mm)")
        panel.set_ylim(bottom=0)
        panel.grid(alpha=0.3)
    panels[-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    fig.suptitle(f"{spec.name}: error against time since the IMU calibration (mean over takes and seeds, "
                 f"{SMOOTH_S:g} s moving mean)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


__all__ = ["plot_against_axis", "plot_against_time"]
