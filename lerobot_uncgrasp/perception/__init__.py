"""Camera frame -> top-down maps on the metric workspace grid -> surface normals.

The one perception path: the twin, the real cell, dataset generation, training and inference all
call these functions.
"""

from lerobot_uncgrasp.perception.normals import normals_from_height
from lerobot_uncgrasp.perception.topdown import TopDownMaps, camera_rays, depth_to_points, project_to_grid, valid_depth

__all__ = ["TopDownMaps", "camera_rays", "depth_to_points", "normals_from_height", "project_to_grid", "valid_depth"]
