"""synthcap: simulated multi-view video + IMU capture of a MuJoCo humanoid, and the
visual-inertial fusion model of Gilbert et al. (IJCV 2019)."""

from synthcap.errors import (
    CalibrationFormatError,
    ConfigError,
    InputFormatError,
    MotionFormatError,
    SensorFormatError,
    SynthcapError,
)

__version__ = "0.1.0"

from synthcap.envs import register_when_imported  # noqa: E402  (after the errors the env module uses)

# gymnasium id "synthcap/MocapReplay-v0": registered when Gymnasium loads (importing synthcap does not load it)
register_when_imported()

__all__ = [
    "CalibrationFormatError",
    "ConfigError",
    "InputFormatError",
    "MotionFormatError",
    "SensorFormatError",
    "SynthcapError",
    "__version__",
]
