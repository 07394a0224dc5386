"""The main-job demo: replay the built-in walking motion through a rig and write the mattes,
part labels and RGB of every view plus a contact sheet.

Output files in ``out_dir``:
    ``mattes.npz``: ``matte (T, V, H, W)`` uint8, soft matte times 255 (divide by 255);
    ``labels.npz``: ``labels (T, V, H, W)`` uint8 part labels (0 background);
    ``visible.npz``: ``foreground_pixels (T, V)`` and ``visible (T, V)``;
    ``rgb_<camera>.mp4``: RGB video per view (mp4v, 60 fps);
    ``clean_plate_<camera>.png``: the background plate per view;
    ``calibration.cal``: the cameras at the rendered resolution (TotalCapture format);
    ``contact_sheet.png``: all views of the middle frame, matte | labels | RGB;
    ``meta.json``: camera and segment names, fps, sizes.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from synthcap.body.humanoid import build_humanoid
from synthcap.cameras import load_rig, write_calibration
from synthcap.motion.procedural import default_motion, default_skeleton
from synthcap.render.contact_sheet import contact_sheet, write_contact_sheet
from synthcap.render.pool import DEFAULT_WORKERS, RenderPool
from synthcap.render.renderer import DEFAULT_HEIGHT, DEFAULT_WIDTH, RenderConfig
from synthcap.render.scene import HUMAN_PREFIX, Scene, SceneConfig, build_scene
from synthcap.replay import KinematicReplay

DEMO_CHANNELS = ("matte", "labels", "rgb")


@dataclass(frozen=True)
class DemoResult:
    """What :func:`render_demo` wrote (iterating yields every file's path) and the rate it
    rendered at (frames/s, all views, including writing the videos)."""

    out_dir: Path
    contact_sheet: Path
    files: tuple[Path, ...]
    frames: int
    views: int
    render_fps: float

    def __iter__(self) -> Iterator[Path]:
        return iter(self.files)


def default_scene(
    rig: str = "totalcapture",
    plate: str = "studio",
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    seed: int = 0,
    shape: str = "male",
) -> Scene:
    """The built-in TC21 skeleton's humanoid in a plate, seen by a rig.

    Args:
        rig: rig preset name or file (:func:`~synthcap.cameras.load_rig`).
        plate: background plate preset.
        width: image width (px); height: image height (px); the rig's cameras are scaled to it.
        seed: seeds the plate and the outfit.
        shape: body-shape preset or TOML file.

    Returns:
        The compiled scene.

    Raises:
        ConfigError: an unknown or bad rig, plate or shape.
    """
    humanoid = build_humanoid(default_skeleton(), shape)
    cameras = load_rig(rig, width, height)
    return build_scene(humanoid, cameras, SceneConfig(plate=plate, plate_seed=seed, appearance_seed=seed))


def render_demo(
    out_dir: str | Path,
    seconds: float = 3.0,
    rig: str = "totalcapture",
    plate: str = "studio",
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    seed: int = 0,
    workers: int = DEFAULT_WORKERS,
) -> DemoResult:
    """Render ``seconds`` of the default walk through ``rig``; see the module doc for the files.

    Args:
        out_dir: output folder (made if missing; files in it are replaced).
        seconds: length of the walk (s), at 60 Hz.
        rig: rig preset name or file.
        plate: background plate preset.
        width: image width (px); height: image height (px).
        seed: seeds the walk, the plate and the outfit.
        workers: render processes (:class:`~synthcap.render.pool.RenderPool`).

    Returns:
        What was written, with the render rate (frames/s over all views, including writing the
        videos).

    Raises:
        ConfigError: an unknown or bad rig, plate or shape.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = default_scene(rig, plate, width, height, seed)
    motion = default_motion("walk", seconds, seed)
    qpos = KinematicReplay(scene.model, scene.humanoid, prefix=HUMAN_PREFIX).qpos(motion)
    config = RenderConfig(width, height)
    names = [c.name for c in scene.cameras]
    T, V = len(qpos), len(names)
    mattes = np.empty((T, V, height, width), np.uint8)
    labels = np.empty((T, V, height, width), np.uint8)
    fg = np.empty((T, V), np.int64)
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")
    videos = [cv2.VideoWriter(str(out_dir / f"rgb_{n}.mp4"), fourcc, motion.fps, (width, height)) for n in names]
    middle = T // 2
    sheet_frame = None
    start = time.perf_counter()
    with RenderPool(scene.model, scene.cameras, scene.geom_labels, config, workers) as pool:
        for t, frame in enumerate(pool.render(qpos, DEMO_CHANNELS, copy=False)):
            np.multiply(frame["matte"], 255.0, out=frame["matte"])
            np.rint(frame["matte"], out=frame["matte"])
            mattes[t] = frame["matte"]
            labels[t] = frame["labels"]
            fg[t] = frame["foreground_pixels"]
            for v, video in enumerate(videos):
                video.write(np.ascontiguousarray(frame["rgb"][v, ..., ::-1]))
            if t == middle:
                sheet_frame = {k: a.copy() for k, a in frame.items()}
                sheet_frame["matte"] = sheet_frame["matte"] / np.float32(255.0)
        fps = T / (time.perf_counter() - start)
        plates = pool.clean_plates()
    for video in videos:
        video.release()
    for name, plate_img in zip(names, plates):
        cv2.imwrite(str(out_dir / f"clean_plate_{name}.png"), np.ascontiguousarray(plate_img[..., ::-1]))
    np.savez_compressed(out_dir / "mattes.npz", matte=mattes)
    np.savez_compressed(out_dir / "labels.npz", labels=labels)
    np.savez_compressed(out_dir / "visible.npz", foreground_pixels=fg, visible=fg > 0)
    write_calibration(out_dir / "calibration.cal", list(scene.cameras))
    assert sheet_frame is not None
    when = f"frame {middle} of {T} ({middle / motion.fps:.2f} s)"
    title = f"{rig} rig, {plate} plate, default walk, {when}, {width}x{height}"
    sheet = contact_sheet(sheet_frame, names, scene.segment_names, title=title)
    sheet_path = write_contact_sheet(out_dir / "contact_sheet.png", sheet)
    meta = {
        "fps": motion.fps, "frames": T, "width": width, "height": height, "cameras": names,
        "segment_names": list(scene.segment_names), "matte_scale": 1 / 255, "rig": rig, "plate": plate,
        "seed": seed, "render_fps": fps,
    }  # fmt: skip
    (out_dir / "meta.json").write_text(json.dumps(meta, indent=2))
    files = [out_dir / f for f in ("mattes.npz", "labels.npz", "visible.npz", "calibration.cal", "meta.json")]
    files += [out_dir / f"rgb_{n}.mp4" for n in names] + [out_dir / f"clean_plate_{n}.png" for n in names]
    return DemoResult(out_dir, sheet_path, tuple(files + [sheet_path]), T, V, fps)
