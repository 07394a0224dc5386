"""Per-frame cost of the vision channels for 8 views at the default render size (480 x 270):
the simulated 2D detector, the windowed semantic channels (fast path) against the dense
reference (belief maps (V, J, H, W) then argmax / group max), and the subtraction matte.

    MUJOCO_GL=egl .venv/bin/python scripts/bench_vision.py [--repeats 20]

Prints milliseconds per frame and the ratio dense / fast measured in the same run.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from synthcap.motion.procedural import default_motion
from synthcap.render import MultiViewRenderer, RenderConfig
from synthcap.render.demo import default_scene
from synthcap.render.scene import HUMAN_PREFIX
from synthcap.replay import KinematicReplay
from synthcap.vision.detector2d import belief_maps, detector_preset, joint_positions, simulate_detections
from synthcap.vision.matting import background_subtraction_matte
from synthcap.vision.semantic import semantic_channels, semantic_channels_from_detections
from synthcap.host import describe, load_line, mean_call_ms

W, H = 480, 270


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    print(describe())
    scene = default_scene(width=W, height=H)
    data = mujoco.MjData(scene.model)
    KinematicReplay(scene.model, scene.humanoid, prefix=HUMAN_PREFIX).set_frame(data, default_motion("walk", 3.0, 0), 45)
    with MultiViewRenderer(scene.model, scene.cameras, scene.geom_labels, RenderConfig(W, H)) as r:
        frame = r.render(data, ("labels", "depth", "rgb"))
        plates = r.clean_plates(data)
    h = scene.humanoid
    joints = joint_positions(scene.model, data, h.site_names, h.skeleton.names, "tc17", HUMAN_PREFIX)
    cameras = [c.scaled(W, H) for c in scene.cameras]
    rng = np.random.default_rng(0)
    print(f"8 views at {W}x{H}, TC17, ms per frame (mean of {args.repeats})")
    for preset in ("perfect", "openpose_like", "noisy"):
        config = detector_preset(preset)
        det = simulate_detections(joints, cameras, config, rng, frame["labels"], frame["depth"])
        t_det = mean_call_ms(lambda: simulate_detections(joints, cameras, config, rng, frame["labels"], frame["depth"]), args.repeats)
        for mode in ("label", "groups", "limbs"):
            t_fast = mean_call_ms(lambda: semantic_channels_from_detections(det, W, H, mode), args.repeats)
            t_dense = mean_call_ms(lambda: semantic_channels(belief_maps(det, W, H), mode, joint_names=det.joint_names), max(args.repeats // 4, 2))
            print(f"  {preset:14s} {mode:7s} detector {t_det:6.2f}  channels fast {t_fast:6.2f}  "
                  f"detector+channels {t_det + t_fast:6.2f}  dense reference {t_dense:7.1f}  ratio {t_dense / t_fast:5.1f}x")
    t_matte = mean_call_ms(lambda: background_subtraction_matte(frame["rgb"], plates), max(args.repeats // 4, 2))
    print(f"  background_subtraction_matte, 8 views: {t_matte:.1f} ms")
    print(load_line())


if __name__ == "__main__":
    main()
