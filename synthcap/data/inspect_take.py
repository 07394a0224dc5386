"""``synthcap inspect <take.h5>``: the schema summary of a take file and a contact sheet PNG.

The summary lists the root attributes, what a synthetic take records of what made it (its
input digest, checked against its tables, and every table's values as ``table.key = value``
lines; :mod:`synthcap.data.provenance`), and every dataset.

The contact sheet (matplotlib, Agg) shows one frame: per view a column (cropped around the projected joints) with the matte and
the ground-truth skeleton projected through the view's camera (TC21 bones; joints the rig
lacks are left out), the semantic channels (each channel a colour, its value the
brightness), and the RGB / part labels when the take stores them; below, the IMU traces
over the whole take (acceleration magnitude, angular-rate magnitude per sensor, the chosen
frame marked).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np

from synthcap.data.hdf5_take import check_take_file, open_take, take_inputs_of
from synthcap.data.provenance import NOT_RECORDED, canonical_json, inputs_digest
from synthcap.motion.joint_sets import TC21_PARENTS
from synthcap.render.contact_sheet import colourise_labels

_CHANNEL_COLOURS = np.array([[1.0, 0.9, 0.2], [0.2, 0.6, 1.0], [1.0, 0.3, 0.3], [0.3, 1.0, 0.4], [1.0, 0.4, 1.0],
                             [0.3, 1.0, 1.0], [1.0, 0.6, 0.2]], np.float32)


def schema_lines(path: str | Path) -> list[str]:
    """Human-readable summary of a take file.

    Args:
        path: the take file.

    Returns:
        Text lines: root attributes, the recorded inputs (:func:`input_lines`), then every
        dataset's shape, dtype, chunks and filter.

    Raises:
        TakeFileError: not a complete, readable take file.
    """
    check_take_file(path)
    lines = [f"take file   {path}"]
    with h5py.File(path, "r") as f:
        for key in ("format", "schema_version", "complete", "name", "source", "fps", "num_frames", "num_views",
                    "motion_type", "subject", "seed", "imu_names", "semantic_channels", "segment_names"):
            lines.append(f"  @{key:<18} {f.attrs[key]}")
        spec = json.loads(f.attrs["spec"])
        if spec:
            lines.append(f"  @{'spec':<18} {json.dumps(spec, sort_keys=True)}")
        cams = json.loads(f.attrs["cameras"])
        lines.append(f"  @{'cameras':<18} {len(cams)}: " + ", ".join(f"{c['name']} {c['width']}x{c['height']}" for c in cams))
        synthetic = str(f.attrs["source"]) == "synthetic"
        datasets: list[str] = []

        def visit(name: str, obj) -> None:
            if isinstance(obj, h5py.Dataset):
                comp = f"{obj.compression}" if obj.compression else "raw"
                datasets.append(f"  /{name:<22} {str(obj.shape):<26} {str(obj.dtype):<8} chunks={obj.chunks} {comp}")

        f.visititems(visit)
    return lines + (input_lines(path) if synthetic else []) + datasets


def input_lines(path: str | Path) -> list[str]:
    """What a synthetic take records of what made it, as text lines.

    Args:
        path: a synthetic take file.

    Returns:
        ``@inputs_digest`` (and whether it matches the stored tables, spec and synthesis
        version) and one ``@inputs  table.key = value`` line per value of every table (lists
        as compact JSON); for a take made before takes recorded them, one line saying
        ``not recorded (made by an older synthcap)``.

    Raises:
        TakeFileError: not a complete take file, or its tables do not parse.
    """
    record = take_inputs_of(path)
    if record is None:
        return [f"  @{'inputs':<18} {NOT_RECORDED}"]
    again = inputs_digest(record["inputs"], record["spec"], record["synthesis_version"])
    check = "matches its tables" if again == record["inputs_digest"] else f"does NOT match its tables ({again})"
    lines = [f"  @{'inputs_digest':<18} sha256 {record['inputs_digest']} ({check})"]
    for name in sorted(record["inputs"]):
        lines += [f"  @{'inputs':<18} {key} = {value}" for key, value in _leaves(record["inputs"][name], name)]
    return lines


def _leaves(value, at: str) -> list[tuple[str, str]]:
    """``(dotted key, compact JSON value)`` of every non-table value under ``value``."""
    if isinstance(value, dict) and value:
        return [leaf for k in sorted(value) for leaf in _leaves(value[k], f"{at}.{k}")]
    return [(at, canonical_json(value))]


def _skeleton_segments(cam, joints: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    proj = cam.project(joints)
    ok = proj.in_front & np.isfinite(joints).all(axis=1)
    return [(proj.pixels[j], proj.pixels[p]) for j, p in enumerate(TC21_PARENTS) if p >= 0 and ok[j] and ok[p]]


def _person_box(cam, joints: np.ndarray, pad: float = 0.3) -> tuple[float, float, float, float]:
    """``(x0, x1, y0, y1)`` pixel limits (2:3 box) around the projected joints, padded; the whole image if none."""
    proj = cam.project(joints[np.isfinite(joints).all(axis=1)])
    px = proj.pixels[proj.in_image]
    if len(px) < 2:
        return -0.5, cam.width - 0.5, -0.5, cam.height - 0.5
    lo, hi = px.min(axis=0), px.max(axis=0)
    size = max(hi[0] - lo[0], (hi[1] - lo[1]) / 1.5) * (1 + 2 * pad) + 8
    cx, cy = (lo + hi) / 2
    return cx - size / 2, cx + size / 2, cy - size * 0.75, cy + size * 0.75


def _semantic_rgb(channels: np.ndarray) -> np.ndarray:
    """``(C, H, W)`` in [0, 1] -> ``(H, W, 3)``: each channel its colour, the max over channels."""
    colours = _CHANNEL_COLOURS[np.arange(channels.shape[0]) % len(_CHANNEL_COLOURS)]
    return np.clip((channels[..., None] * colours[:, None, None, :]).max(axis=0), 0.0, 1.0)


def contact_sheet_figure(take, frame: int):
    """A matplotlib Figure of ``frame`` of ``take`` (see the module doc)."""
    import matplotlib  # deferred: matplotlib is heavy

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    info, s = take.info, take.sample(frame)
    V = info.num_views
    rows = ["matte + skeleton"] + (["semantic"] if s.semantic is not None else [])
    rows += (["rgb"] if s.rgb is not None else []) + (["labels"] if s.labels is not None else [])
    rows = rows if V else []  # a take without cameras (IMU-only TotalCapture): the IMU traces alone
    H, W = s.mattes.shape[1:]
    col = 2.2  # inches per view
    box = [_person_box(info.cameras[v], s.joints) for v in range(V)]
    aspect = max(((b[3] - b[2]) / (b[1] - b[0]) for b in box), default=1.0)
    fig = plt.figure(figsize=(col * max(V, 3), col * aspect * len(rows) + 3.0), dpi=110, layout="constrained")
    grid = fig.add_gridspec(len(rows) + 2, max(V, 1), height_ratios=[col * aspect] * len(rows) + [1.3, 1.3])
    for v in range(V):
        x0, x1, y0, y1 = box[v]
        for r, row in enumerate(rows):
            ax = fig.add_subplot(grid[r, v])
            if row == "matte + skeleton":
                ax.imshow(s.mattes[v], cmap="gray", vmin=0, vmax=1)
                for a, b in _skeleton_segments(info.cameras[v], s.joints):
                    ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:orange", lw=1.2)
            elif row == "semantic":
                ax.imshow(_semantic_rgb(s.semantic[v]))
            elif row == "rgb":
                ax.imshow(s.rgb[v])
            else:
                ax.imshow(colourise_labels(s.labels[v], len(info.attrs.get("segment_names", ())) or 1))
            ax.set_xlim(x0, x1)
            ax.set_ylim(y1, y0)
            ax.set_xticks([])
            ax.set_yticks([])
            if v == 0:
                ax.set_ylabel(row, fontsize=7)
            if r == 0:
                ax.set_title(info.cameras[v].name, fontsize=8)
    _imu_axes(fig, grid, len(rows), take, frame)
    channels = ", ".join(info.semantic_channels) or "none"
    fig.suptitle(f"{info.name}: frame {frame} of {take.num_frames} ({frame / info.fps:.2f} s), {info.motion_type}, "
                 f"{info.subject}, semantic channels: {channels}", fontsize=9)
    return fig


def _imu_axes(fig, grid, row: int, take, frame: int) -> None:
    t = np.arange(take.num_frames) / take.info.fps
    acc = np.linalg.norm(np.asarray(take.imu_acceleration), axis=-1)
    gyro = np.linalg.norm(np.asarray(take.imu_gyro), axis=-1)
    for k, (values, label) in enumerate(((acc, "|acc| m/s²"), (gyro, "|gyro| rad/s"))):
        ax = fig.add_subplot(grid[row + k, :])
        for i, name in enumerate(take.info.imu_names):
            ax.plot(t, values[:, i], lw=0.8, label=name)
        ax.axvline(frame / take.info.fps, color="k", lw=0.8, ls="--")
        ax.set_ylabel(label, fontsize=7)
        ax.tick_params(labelsize=6)
        if k == 0:
            ax.legend(fontsize=5, ncol=7, loc="upper right")
        else:
            ax.set_xlabel("time (s)", fontsize=7)


def write_take_contact_sheet(path: str | Path, out: str | Path | None = None, frame: int | None = None) -> Path:
    """Write the contact sheet PNG of one frame of a take file.

    Args:
        path: the take file.
        out: the PNG to write (default: ``path`` with suffix ``.png``); its folder is made.
        frame: the frame index (default: the middle one, ``T // 2``).

    Returns:
        The PNG's path.

    Raises:
        TakeFileError: ``path`` is not a complete, readable take file.
        IndexError: ``frame`` is outside ``[0, T)``.
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    out = Path(out) if out is not None else path.with_suffix(".png")
    with open_take(path) as take:
        frame = take.num_frames // 2 if frame is None else frame
        if not 0 <= frame < take.num_frames:
            raise IndexError(f"{path}: take has {take.num_frames} frames, asked for frame {frame}")
        fig = contact_sheet_figure(take, frame)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def run_inspect(args: argparse.Namespace) -> int:
    """Print the schema summary of the take file of the parsed ``args`` (``take``) and write its
    contact sheet (``frame``, ``out``); returns the exit code 0."""
    for line in schema_lines(args.take):
        print(line)
    print(f"wrote       {write_take_contact_sheet(args.take, args.out, args.frame)}")
    return 0
