"""The simulator driver and the dataset generator.

:mod:`.synthesis` turns one :class:`~synthcap.synth.synthesis.TakeSpec` (motion, body, rig,
IMU preset, detector, faults, seed) into one take: MuJoCo replay, rendered mattes and
semantic channels, simulated IMUs and 2D detections, written through :mod:`synthcap.data`.
:mod:`.generate_config` reads and validates a generator job file; :mod:`.generate` makes a
dataset of takes from it (``synthcap generate``: worker processes or Ray, atomic take files,
resume). Downstream stages read takes through :mod:`synthcap.data` only, never this package.
"""
