"""The resolved inputs of one take: every asset a :class:`~synthcap.synth.synthesis.TakeSpec`
names, loaded, as the synthesizer uses it.

:func:`resolve_take_inputs` loads them once (IMU preset, rig, body shape, plate, matte
faults, 2D detector, the vision settings, the motion files' sha256);
:class:`~synthcap.synth.synthesis.TakeSynthesizer` makes its take from these objects, and
:meth:`TakeInputs.tables` turns them into the JSON tables the take records
(:mod:`synthcap.data.provenance`). The tables hold configuration, not draws: the body
shape before its random girths, the detector after ``semantic_sigma`` (a spec setting)
widened its beliefs, the cameras of a named rig at the take's image size; a ``"random"``
rig records how it is drawn (its cameras are in the take itself), as the seed decides them.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from synthcap.body.shapes import BodyShape, load_body_shape
from synthcap.cameras.model import Camera
from synthcap.cameras.rigs import Rig, load_rig, read_rig
from synthcap.data.hdf5_take import camera_to_dict
from synthcap.data.provenance import plain
from synthcap.imu.config import ImuConfig
from synthcap.imu.simulate import resolve_config
from synthcap.motion.formats import source_files
from synthcap.render.plates import PlateSpec, read_plate
from synthcap.vision.centring import CentringConfig
from synthcap.vision.detector_config import DetectorConfig, detector_preset
from synthcap.vision.matte_faults import MatteFaultConfig, load_fault_config
from synthcap.vision.occluders import OccluderConfig

RANDOM_RIG = "random"


@dataclass(frozen=True)
class TakeInputs:
    """The loaded assets of one take.

    Attributes:
        imu: the IMU error model (validated :class:`~synthcap.imu.config.ImuConfig`).
        body: the body-shape preset (before the take's random girths).
        rig: the named rig as loaded (native cameras, capture volume in metres); None for
            ``rig = "random"``.
        cameras: the rig's cameras at the take's image size; None for a random rig.
        plate: the background plate.
        faults: the matte fault preset.
        detector: the simulated 2D detector, its belief width already times
            ``spec.semantic_sigma``; None for ``detector = "none"``.
        occluders: the random props' placement settings.
        centring: the PVH centring's search box (the performer is placed in it).
        motion_files: sha256 (hex) of each file the motion source reads, by path (empty for
            procedural motions).
    """

    imu: ImuConfig
    body: BodyShape
    rig: Rig | None
    cameras: tuple[Camera, ...] | None
    plate: PlateSpec
    faults: MatteFaultConfig
    detector: DetectorConfig | None
    occluders: OccluderConfig
    centring: CentringConfig
    motion_files: dict[str, str]

    def tables(self, spec: Any) -> dict[str, Any]:
        """The JSON tables a take records of its inputs (:mod:`synthcap.data.provenance`):
        ``imu``, ``rig``, ``body``, ``plate``, ``faults``, ``detector`` (None without one),
        ``vision`` and ``motion`` (``spec``: the :class:`~synthcap.synth.synthesis.TakeSpec`
        they were resolved for; typed loosely, as synthesis imports this module)."""
        if self.rig is None:
            rig = {"name": RANDOM_RIG, "generator": "synthcap.cameras.rigs.random_rig",
                   "image_size": [spec.width, spec.height_px]}
        else:
            rig = {"name": self.rig.name, "volume_centre": plain(self.rig.volume_centre),
                   "volume_size": plain(self.rig.volume_size), "cameras": [plain(camera_to_dict(c)) for c in self.cameras]}
        vision = {"centring": plain(self.centring), "occluders": plain(self.occluders)}
        return {"imu": plain(self.imu), "rig": rig, "body": plain(self.body), "plate": plain(self.plate),
                "faults": plain(self.faults), "detector": plain(self.detector), "vision": vision,
                "motion": {"source": spec.motion,
                           "files": [{"path": p, "sha256": h} for p, h in sorted(self.motion_files.items())]}}


def resolve_take_inputs(spec: Any, cache: dict | None = None) -> TakeInputs:
    """Load every asset ``spec`` names.

    Args:
        spec: the take's :class:`~synthcap.synth.synthesis.TakeSpec`.
        cache: a dict kept over many specs of one pass (a generator's resume check): each
            asset is then loaded once per name and size (None: load everything now).

    Returns:
        The :class:`TakeInputs` the synthesizer makes the take from.

    Raises:
        ConfigError: a preset / rig / body / plate / faults / detector name is unknown or its
            file is invalid.
        MotionFormatError: a motion file the source names cannot be read.
    """
    cache = {} if cache is None else cache

    def load(loader, *args):
        key = (loader.__name__, *args)
        if key not in cache:
            cache[key] = loader(*args)
        return cache[key]

    named = spec.rig != RANDOM_RIG
    detector = None
    if spec.detector != "none":
        preset = load(detector_preset, spec.detector)
        detector = dataclasses.replace(preset, sigma_scale=preset.sigma_scale * spec.semantic_sigma)
    return TakeInputs(
        imu=load(resolve_config, spec.imu_preset),
        body=load(load_body_shape, spec.body),
        rig=load(read_rig, spec.rig) if named else None,
        cameras=tuple(load(load_rig, spec.rig, spec.width, spec.height_px)) if named else None,
        plate=load(read_plate, spec.plate),
        faults=load(load_fault_config, spec.faults),
        detector=detector,
        occluders=OccluderConfig(count=spec.occluders),
        centring=CentringConfig(),
        motion_files={str(p): _file_sha256(str(p), *_stamp(p)) for p in source_files(spec.motion)},
    )


def _stamp(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_mtime_ns, st.st_size


@lru_cache(maxsize=256)
def _file_sha256(path: str, mtime_ns: int, size: int) -> str:
    """sha256 of a file (cached per path, modification time and size: a planned dataset
    names the same clip for many takes)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


__all__ = ["RANDOM_RIG", "TakeInputs", "resolve_take_inputs"]
