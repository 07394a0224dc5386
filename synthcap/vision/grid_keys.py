"""The PVH grid's config keys: defaults and allowed ranges, free of numpy so that command-line
parsers and option types can name them (:mod:`synthcap.vision.voxel_grid` re-exports them and
validates a grid, :func:`~synthcap.vision.voxel_grid.config_grid`)."""

from __future__ import annotations

# The paper's grid (Sec. 4.5.4): 30^3 voxels over a 2 x 2 x 2 m volume (67 mm voxels); a config key of the
# generator ([output] pvh_resolution / pvh_size), the env, the TotalCapture reader and the pipeline (the
# convnet's training grid).
DEFAULT_RESOLUTION = 30
DEFAULT_SIZE = 2.0
# What a config may name: 8 voxels is the smallest input of the convnet (Table 1's strides), 128^3 x 6 channels
# is 25 MB a frame (the paper's Table 9 tries 16 to 48); the edge in metres: a child to a crowd.
RESOLUTION_RANGE = (8, 128)
SIZE_RANGE = (0.5, 10.0)
