import math

import numpy as np
import pytest
import torch

from lerobot_uncgrasp.cell.spec import CameraSpec, load_cell
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.perception import (
    TopDownMaps,
    depth_to_points,
    normals_from_height,
    project_to_grid,
    surface_centred_pixels,
)

GRID = WorkspaceGrid(height=24, width=32)  # 12.5 mm cells over the real bin


def _camera(T=None, width=160, height=120) -> CameraSpec:
    """The cell's D415 scaled down to 160x120 (about 5 mm per pixel at the bin: no holes on a 12.5 mm grid)."""
    cam = load_cell().camera
    k = width / cam.width
    return CameraSpec(width, height, cam.fx * k, cam.fy * k, cam.cx * k, cam.cy * k,
                      cam.T_base_camera if T is None else T, cam.depth_min, cam.depth_max)


def _render_plane(camera: CameraSpec, point, normal) -> np.ndarray:
    """Exact depth (h, w) of the plane through `point` with `normal` (base frame), by ray casting."""
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones(u.shape)], -1)
    R, o = camera.T_base_camera[:3, :3], camera.T_base_camera[:3, 3]
    dirs = rays @ R.T
    t = ((np.asarray(point) - o) @ normal) / (dirs @ normal)
    return t.astype(np.float32)  # the camera-frame z of rays with unit z is the ray parameter


def _color(camera):
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)


def _tilted_pose(angle):
    """Looking down, then turned about the base y axis by `angle` around the bin centre."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.array([0.5, 0.0, 0.0]) - R @ np.array([0, 0, 0.75])
    return T


@pytest.mark.parametrize("T", [None, _tilted_pose(0.25)], ids=["top_down", "tilted_camera"])
def test_plane_at_known_depth_projects_to_its_height(T):
    camera = _camera(T)
    depth = _render_plane(camera, (0.5, 0.0, 0.04), np.array([0.0, 0.0, 1.0]))
    maps = project_to_grid(_color(camera), depth, camera, GRID)
    assert maps.mask.all()
    np.testing.assert_allclose(maps.height, 0.04, atol=1e-5)
    assert maps.height.dtype == np.float32 and maps.mask.dtype == bool and maps.color.dtype == np.uint8


def test_points_land_in_the_cells_the_grid_names():
    camera = _camera()
    depth = _render_plane(camera, (0.5, 0.0, 0.0), np.array([0.0, 0.0, 1.0]))
    pts, idx = depth_to_points(depth, camera)
    assert len(idx) == depth.size
    # Pixel (u, v) at the image centre sees the point under the camera; +u goes along +x, +v along -y.
    centre = (camera.height // 2) * camera.width + camera.width // 2
    right, down = centre + 10, centre + 10 * camera.width
    assert np.allclose(pts[centre, :2], [0.5, 0.0], atol=1e-3)
    assert pts[right, 0] > pts[centre, 0] and pts[down, 1] < pts[centre, 1]


def test_highest_point_wins_and_brings_its_color():
    camera = _camera()
    floor = _render_plane(camera, (0.5, 0.0, 0.0), np.array([0.0, 0.0, 1.0]))
    box_top = _render_plane(camera, (0.5, 0.0, 0.06), np.array([0.0, 0.0, 1.0]))
    pts, _ = depth_to_points(box_top, camera)
    on_box = (np.abs(pts[:, 0] - 0.55) < 0.03) & (np.abs(pts[:, 1] - 0.05) < 0.03)
    depth = np.where(on_box.reshape(floor.shape), box_top, floor)
    color = np.zeros((*depth.shape, 3), np.uint8)
    color[on_box.reshape(floor.shape)] = (255, 0, 0)
    maps = project_to_grid(color, depth, camera, GRID)
    row, col = (int(np.floor(v + 0.5)) for v in GRID.xy_to_pixel(0.55, 0.05))
    assert maps.height[row, col] == pytest.approx(0.06, abs=1e-5)
    assert tuple(maps.color[row, col]) == (255, 0, 0)
    assert maps.height[0, 0] == pytest.approx(0.0, abs=1e-5) and tuple(maps.color[0, 0]) == (0, 0, 0)


def test_invalid_depth_is_masked_never_a_confident_value():
    camera = _camera()
    depth = _render_plane(camera, (0.5, 0.0, 0.05), np.array([0.0, 0.0, 1.0]))
    pts, _ = depth_to_points(depth, camera)
    hole = ((np.abs(pts[:, 0] - 0.45) < 0.04) & (np.abs(pts[:, 1]) < 0.04)).reshape(depth.shape)
    third = hole & (np.arange(depth.shape[1])[None] % 3 == 0)
    depth[hole] = np.nan
    depth[third] = 0.0
    depth[hole & (np.arange(depth.shape[0])[:, None] % 4 == 0)] = np.inf
    depth[hole & (np.arange(depth.shape[0])[:, None] % 4 == 1)] = 5.0  # beyond depth_max
    maps = project_to_grid(_color(camera), depth, camera, GRID)
    r0, c0 = (int(np.floor(v + 0.5)) for v in GRID.xy_to_pixel(0.45, 0.0))
    assert not maps.mask[r0 - 1:r0 + 2, c0 - 1:c0 + 2].any()
    assert np.all(maps.height[~maps.mask] == 0) and np.all(maps.color[~maps.mask] == 0)
    assert np.isfinite(maps.height).all()
    np.testing.assert_allclose(maps.height[maps.mask], 0.05, atol=1e-5)
    pts, idx = depth_to_points(depth, camera)
    assert np.isfinite(pts).all() and not np.isin(np.flatnonzero(hole.ravel()), idx).any()


def test_all_invalid_frame_gives_an_all_invalid_map():
    camera = _camera()
    depth = np.full((camera.height, camera.width), np.nan, np.float32)
    maps = project_to_grid(_color(camera), depth, camera, GRID)
    assert not maps.mask.any() and np.all(maps.height == 0)


def test_bad_inputs_fail_clearly():
    camera = _camera()
    depth = np.zeros((camera.height, camera.width), np.float32)
    with pytest.raises(ValueError, match="aligned"):
        project_to_grid(np.zeros((10, 10, 3), np.uint8), depth, camera, GRID)
    with pytest.raises(ValueError, match="camera has"):
        project_to_grid(np.zeros((10, 10, 3), np.uint8), np.zeros((10, 10), np.float32), camera, GRID)
    with pytest.raises(TypeError, match="millimetre"):
        project_to_grid(_color(camera), depth.astype(np.uint16), camera, GRID)


def test_env_observation_and_policy_batch_hold_the_same_maps():
    rng = np.random.default_rng(1)
    maps = TopDownMaps(rng.integers(0, 256, (6, 8, 3), dtype=np.uint8), rng.random((6, 8), dtype=np.float32),
                       rng.random((6, 8)) > 0.3)
    obs = maps.to_env_observation()
    height, mask = torch.from_numpy(obs["height"])[None], torch.from_numpy(obs["valid_mask"])[None]
    batch = maps.to_policy_batch()
    assert obs["pixels"]["color"].shape == (6, 8, 3) and obs["pixels"]["color"] is not maps.color
    assert torch.equal(height, batch["observation.height"]) and torch.equal(mask, batch["observation.valid_mask"])
    assert batch["observation.images.color"].shape == (1, 3, 6, 8) and batch["observation.images.color"].max() <= 1


def _plane_heights(a, b, c, grid, mask=None):
    rows, cols = torch.meshgrid(torch.arange(grid.height), torch.arange(grid.width), indexing="ij")
    x, y = grid.pixel_to_xy(rows.float(), cols.float())
    h = (a * x + b * y + c)[None, None].float()
    m = torch.ones_like(h) if mask is None else mask
    return h * m, m


@pytest.mark.parametrize("smoothing", [0, 1])
def test_normals_of_a_tilted_plane(smoothing):
    a, b = 0.3, -0.2  # dh/dx, dh/dy
    height, mask = _plane_heights(a, b, 0.05, GRID)
    normals = normals_from_height(height, mask, GRID.cell_size, smoothing=smoothing)
    expected = torch.tensor([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    assert normals.shape == (1, 3, GRID.height, GRID.width)
    assert torch.allclose(normals[0].permute(1, 2, 0), expected.expand(GRID.height, GRID.width, 3), atol=1e-4)


def test_invalid_neighbours_do_not_corrupt_normals():
    a, b = 0.1, 0.25
    mask = (torch.rand(1, 1, GRID.height, GRID.width, generator=torch.Generator().manual_seed(0)) > 0.3).float()
    height, mask = _plane_heights(a, b, 0.05, GRID, mask)
    height[mask == 0] = float("nan")  # garbage at invalid cells must not matter
    normals = normals_from_height(height, mask, GRID.cell_size, smoothing=1)
    expected = torch.tensor([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    valid = mask[0, 0] > 0
    # A valid cell with a valid neighbour on some side along both axes gets the exact plane normal.
    got = normals[0].permute(1, 2, 0)[valid]
    assert torch.isfinite(normals).all()
    both_axes = _has_neighbour_on_both_axes(mask[0, 0])[valid]
    assert torch.allclose(got[both_axes], expected.expand_as(got[both_axes]), atol=1e-4)
    assert torch.equal(normals[0, :, ~valid], torch.tensor([0.0, 0.0, 1.0])[:, None].expand(3, int((~valid).sum())))


def _has_neighbour_on_both_axes(m):
    p = torch.nn.functional.pad(m, (1, 1, 1, 1))
    horizontal = (p[1:-1, :-2] + p[1:-1, 2:]) > 0
    vertical = (p[:-2, 1:-1] + p[2:, 1:-1]) > 0
    return horizontal & vertical


def test_normals_reject_bad_shapes():
    with pytest.raises(ValueError, match="B, 1, H, W"):
        normals_from_height(torch.zeros(4, 4), torch.ones(4, 4), 0.01)


def _face_and_neighbours() -> torch.Tensor:
    """(1, 20, 24) heights: a 6 x 8 face 50 mm up (rows 4-9, cols 4-11), a face of the same height one floor
    cell to its right (cols 13-18), and a 20 mm taller block on its lower edge (rows 10-12, cols 4-11)."""
    height = torch.zeros(1, 20, 24)
    height[0, 4:10, 4:12] = 0.05
    height[0, 4:10, 13:19] = 0.05
    height[0, 10:13, 4:12] = 0.07
    return height


def test_a_pick_moves_to_the_middle_of_its_own_face_and_nowhere_else():
    height = _face_and_neighbours()
    allowed = torch.ones_like(height, dtype=torch.bool)
    centred = surface_centred_pixels(height, allowed, torch.tensor([[5, 10]]), radius=7.0, max_step=0.008)
    r, c = centred[0].tolist()
    # The rim cells (a neighbour 50 or 20 mm off) belong to no surface, so the face's surface is rows 5-8, cols 5-10:
    # the pick one cell from the right rim moves to the cell nearest that surface's centroid (6.5, 7.5) in the disc.
    assert height[0, r, c] == 0.05 and 5 <= r <= 8 and 5 <= c <= 10
    assert (r, c) == (6, 7)
    # The same-height face across the floor gap and the taller block are other surfaces: without the step rule
    # their cells would pull the centroid over the gap or onto the block.
    assert c < 12 and r < 10
    # The middle of a face stays where it is, and no pick (-1) stays none.
    assert surface_centred_pixels(height, allowed, torch.tensor([[6, 7]]), 7.0, 0.008)[0].tolist() == [6, 7]
    assert surface_centred_pixels(height, allowed, torch.tensor([[-1, -1]]), 7.0, 0.008)[0].tolist() == [-1, -1]


def test_a_centred_pick_lands_only_on_allowed_cells_and_each_sample_on_its_own():
    height = _face_and_neighbours().expand(2, -1, -1).clone()
    allowed = torch.ones_like(height, dtype=torch.bool)
    allowed[1, 6:8, 6:9] = False  # the middle of the face was refused in this episode
    centred = surface_centred_pixels(height, allowed, torch.tensor([[5, 10], [5, 10]]), 7.0, 0.008)
    assert centred[0].tolist() == [6, 7]
    r, c = centred[1].tolist()
    assert bool(allowed[1, r, c]) and height[1, r, c] == 0.05 and (r, c) != (5, 10)
    # A pick at the map's corner keeps inside the map.
    corner = surface_centred_pixels(torch.zeros(1, 20, 24), torch.ones(1, 20, 24, dtype=torch.bool),
                                    torch.tensor([[0, 23]]), 7.0, 0.008)
    r, c = corner[0].tolist()
    assert 0 <= r < 20 and 0 <= c < 24 and (r, c) != (0, 23)
