"""Camera frame -> top-down maps on the metric workspace grid -> surface normals.

The one perception path: the twin, the real cell, dataset generation, training and inference all
call these functions.
"""

from lerobot_uncgrasp.perception.normals import normals_from_height
from lerobot_uncgrasp.perception.surfaces import largest_neighbour_step, surface_centred_pixels
from lerobot_uncgrasp.perception.topdown import (
    COLOR_LEVELS,
    TopDownMaps,
    camera_rays,
    color_to_unit,
    depth_to_points,
    project_to_grid,
    valid_depth,
)

__all__ = [
    "COLOR_LEVELS", "TopDownMaps", "camera_rays", "color_to_unit", "depth_to_points", "largest_neighbour_step",
    "normals_from_height", "project_to_grid", "surface_centred_pixels", "valid_depth",
]
