import math

import numpy as np
import pytest
import torch

from lerobot_uncgrasp.cell.workspace import WorkspaceGrid, approach_from_angles
from lerobot_uncgrasp.datasets.labels import (
    LabelConfig,
    best_label_grasp,
    heuristic_labels,
    heuristic_targets,
    rim_geometry,
    surface_centre_distance,
)
from lerobot_uncgrasp.perception import TopDownMaps

GRID = WorkspaceGrid(height=48, width=64)  # 6.25 mm cells: the 30 mm cup covers a disc of radius 2.4 cells


def _xy():
    rows, cols = np.mgrid[0:GRID.height, 0:GRID.width]
    return GRID.pixel_to_xy(rows, cols)


def _maps(height, mask=None):
    mask = np.ones(height.shape, bool) if mask is None else mask
    return TopDownMaps(np.zeros((*height.shape, 3), np.uint8), (height * mask).astype(np.float32), mask)


def _box(cx, cy, sx, sy, h):
    x, y = _xy()
    return np.where((np.abs(x - cx) <= sx / 2) & (np.abs(y - cy) <= sy / 2), h, 0.0)


def _sphere(cx, cy, r):
    x, y = _xy()
    d2 = (x - cx) ** 2 + (y - cy) ** 2
    return np.where(d2 < r * r, np.sqrt(np.clip(r * r - d2, 0, None)), 0.0)


def _cell(x, y):
    r, c = GRID.xy_to_pixel(x, y)
    return int(np.floor(r + 0.5)), int(np.floor(c + 0.5))


def test_centre_of_a_flat_box_top_beats_its_edge_and_the_floor_is_zero():
    labels = heuristic_labels(_maps(_box(0.5, 0.0, 0.10, 0.08, 0.04)), GRID.cell_size)
    centre = labels.q[_cell(0.5, 0.0)]
    near_edge = labels.q[_cell(0.5 + 0.05 - 0.004, 0.0)]
    assert centre == pytest.approx(1.0, abs=1e-4)
    assert near_edge < centre - 0.1
    assert labels.q[_cell(0.35, 0.1)] == 0.0  # the floor
    assert labels.q.min() >= 0 and labels.q.max() <= 1
    assert labels.objects[_cell(0.5, 0.0)] and not labels.objects[_cell(0.35, 0.1)]
    assert labels.mask.all() and labels.q.dtype == np.float32 and labels.action.shape == (2, *GRID.shape)


def test_flat_face_beats_a_sphere():
    height = np.maximum(_box(0.4, 0.0, 0.08, 0.08, 0.03), _sphere(0.6, 0.0, 0.03))
    labels = heuristic_labels(_maps(height), GRID.cell_size)
    assert labels.q[_cell(0.4, 0.0)] > labels.q[_cell(0.6, 0.0)] + 0.2
    assert labels.q[_cell(0.6, 0.0)] > 0  # the sphere's top is still an object


def test_lever_labels_rank_a_long_blocks_middle_above_its_ends_and_each_touching_block_has_its_own_centre():
    """`lever_scale`: a lift far out on an object tears it off, so Q falls with the distance from the centre of the
    surface under the cup; a height step separates two touching blocks into two surfaces."""
    long_bar = _box(0.45, 0.0, 0.16, 0.08, 0.02)  # 16 cm long: its flat ends are as flat as its middle
    beside = _box(0.6, 0.0, 0.06, 0.08, 0.04)  # touches the bar's end, 2 cm higher
    height = np.maximum(long_bar, beside)
    plain = heuristic_labels(_maps(height), GRID.cell_size)
    lever = heuristic_labels(_maps(height), GRID.cell_size, config=LabelConfig(lever_scale=0.03))
    middle, end = _cell(0.45, 0.0), _cell(0.45 - 0.05, 0.0)
    assert plain.q[middle] == pytest.approx(plain.q[end], abs=1e-3)  # the paper's labels cannot tell them apart
    assert lever.q[middle] > 0.9 and lever.q[end] < 0.3
    assert lever.q[_cell(0.6, 0.0)] > 0.9  # the higher block is a surface of its own, centred on itself

    distance = surface_centre_distance(torch.from_numpy(height.astype(np.float32))[None, None],
                                       torch.from_numpy(height > 0.004)[None, None], GRID.cell_size, 0.008)[0, 0]
    assert float(distance[middle]) < GRID.cell_size and float(distance[end]) == pytest.approx(0.05, abs=GRID.cell_size)
    step = _cell(0.57, 0.0)  # the bar's cell at the step up to the higher block: on no surface
    assert plain.objects[step] and math.isinf(float(distance[step])) and lever.q[step] == 0.0
    assert math.isinf(float(distance[_cell(0.35, 0.1)]))  # the floor
    with pytest.raises(ValueError, match="lever_scale"):
        LabelConfig(lever_scale=0.0)


def test_action_target_points_down_the_normal():
    x, y = _xy()
    slope = math.tan(0.3)  # a wedge rising towards +x by 0.3 rad
    on = (np.abs(x - 0.5) < 0.06) & (np.abs(y) < 0.06)
    height = np.where(on, 0.03 + slope * (x - 0.44), 0.0)
    labels = heuristic_labels(_maps(height), GRID.cell_size)
    r, c = _cell(0.5, 0.0)
    approach = approach_from_angles(*labels.action[:, r, c])
    outward = np.array([-math.sin(0.3), 0.0, math.cos(0.3)])
    np.testing.assert_allclose(approach, -outward, atol=1e-4)
    assert labels.q[r, c] == pytest.approx(1.0, abs=1e-4)  # a plane, however tilted, is flat


def test_invalid_cells_get_no_target_and_lower_their_neighbours():
    height = _box(0.5, 0.0, 0.12, 0.12, 0.04)
    mask = np.ones(height.shape, bool)
    r, c = _cell(0.5, 0.0)
    mask[r, c] = False
    labels = heuristic_labels(_maps(height, mask), GRID.cell_size)
    assert labels.q[r, c] == 0 and labels.mask[r, c] == 0 and not labels.objects[r, c]
    assert 0 < labels.q[r, c + 1] < 1  # a cup over a hole is rated lower
    assert labels.q[_cell(0.5, 0.03)] == pytest.approx(1.0, abs=1e-4)  # away from the hole and the edges


def test_background_subtraction_uses_the_empty_bin():
    x, _ = _xy()
    empty_bin = (0.02 * (x - 0.3) / 0.4).astype(np.float32)  # a floor rising by 2 cm across the bin
    height = np.maximum(empty_bin, _box(0.4, 0.0, 0.06, 0.06, 0.03))
    with_bg = heuristic_labels(_maps(height), GRID.cell_size, background=empty_bin)
    without = heuristic_labels(_maps(height), GRID.cell_size)
    assert not with_bg.objects[_cell(0.65, 0.1)] and without.objects[_cell(0.65, 0.1)]
    assert with_bg.objects[_cell(0.4, 0.0)] and with_bg.q[_cell(0.65, 0.1)] == 0


def test_steep_faces_beyond_max_tilt_score_zero():
    x, _ = _xy()
    height = np.where((np.abs(x - 0.5) < 0.05), 0.05 + math.tan(1.0) * (x - 0.45), 0.0)
    labels = heuristic_labels(_maps(height), GRID.cell_size, config=LabelConfig(max_tilt=0.6))
    assert labels.q[_cell(0.5, 0.0)] == 0 and labels.objects[_cell(0.5, 0.0)]
    free = heuristic_labels(_maps(height), GRID.cell_size, config=LabelConfig(max_tilt=None))
    assert free.q[_cell(0.5, 0.0)] > 0.9


def test_batched_targets_match_single_scene_labels():
    heights = np.stack([_box(0.5, 0.0, 0.1, 0.08, 0.04), _sphere(0.45, 0.05, 0.04)]).astype(np.float32)
    t = heuristic_targets(torch.from_numpy(heights)[:, None], torch.ones(2, 1, *GRID.shape), GRID.cell_size)
    for i in range(2):
        single = heuristic_labels(_maps(heights[i]), GRID.cell_size)
        np.testing.assert_allclose(t["q"][i].numpy(), single.q, atol=1e-6)
        np.testing.assert_allclose(t["action"][i].numpy(), single.action, atol=1e-6)


def test_best_label_grasp_sits_on_the_flattest_object():
    height = np.maximum(_box(0.4, -0.05, 0.08, 0.08, 0.03), _sphere(0.6, 0.05, 0.03))
    maps = _maps(height)
    labels = heuristic_labels(maps, GRID.cell_size)
    action, (r, c) = best_label_grasp(labels, maps, GRID)
    assert labels.q[r, c] == labels.q.max()
    assert abs(action[0] - 0.4) < 0.03 and abs(action[1] + 0.05) < 0.03
    assert action[2] == pytest.approx(0.03, abs=1e-6)
    assert action.dtype == np.float32 and action.shape == (5,)


def test_empty_scene_has_no_positive_target():
    maps = _maps(np.zeros(GRID.shape))
    labels = heuristic_labels(maps, GRID.cell_size)
    assert labels.q.max() == 0 and not labels.objects.any()
    action, pixel = best_label_grasp(labels, maps, GRID)
    assert pixel == (GRID.height // 2, GRID.width // 2) and action[3] == action[4] == 0


def test_the_rim_check_zeroes_cells_whose_cup_overhangs_an_edge_or_lands_on_a_step_and_keeps_a_tops_middle():
    """`rim_max_drop` / `rim_max_planarity`: the twin's seal test on the height map, at 96 x 128 (3.125 mm cells: the
    rim points lie 5 cells out). Around the middle of a 25 x 30 cell box top, 40 mm high, every rim point is on the
    top: kept, with the paper's Q. Within a cup radius of its edge, rim points read the floor 40 mm below: zero,
    where the paper's labels still rate cells above 0. A 6 mm step across a second box is within the cup's reach,
    but no lip seals across it: the planarity check zeroes the cells whose rim straddles it."""
    cell = 0.003125
    height = np.zeros((96, 128), np.float32)
    height[30:55, 10:40] = 0.04
    height[30:60, 60:90] = 0.03
    height[30:60, 75:90] += 0.006  # the step at column 75
    maps = _maps(height)
    paper = heuristic_labels(maps, cell)
    checked = heuristic_labels(maps, cell, config=LabelConfig(rim_max_drop=0.013, rim_max_planarity=0.0026))
    assert checked.q[42, 25] == pytest.approx(paper.q[42, 25]) and checked.q[42, 25] > 0.9
    overhang = (paper.q[42, :40] > 0) & (checked.q[42, :40] == 0)
    assert overhang[35:40].any() and not overhang[15:35].any()  # only within a cup radius of the edge at column 39
    assert checked.q[45, 76] == 0 and checked.q[45, 83] > 0.5  # across the step / on the upper level, 8 cells on
    assert heuristic_labels(maps, cell, config=LabelConfig(rim_max_drop=0.013)).q[45, 76] > 0  # the drop alone passes it
    assert (checked.q <= paper.q + 1e-6).all()  # the check only ever removes cells
    t = torch.from_numpy(height)[None, None]
    valid = torch.ones_like(t)
    valid[..., 47, 25] = 0  # a rim point without depth: no seal is known there
    drop, planarity = rim_geometry(t, valid, 0.015 / cell, 16)
    assert torch.isinf(drop[0, 0, 42, 25]) and torch.isinf(planarity[0, 0, 42, 25])
    assert torch.isinf(drop[0, 0, 0, 0])  # its rim leaves the map
    with pytest.raises(ValueError, match="rim_max_drop"):
        LabelConfig(rim_max_drop=0.0)


def test_bad_config_and_shapes_fail():
    with pytest.raises(ValueError):
        LabelConfig(cup_diameter=0)
    with pytest.raises(ValueError, match="B, 1, H, W"):
        heuristic_targets(torch.zeros(4, 4), torch.ones(4, 4), 0.01)


def test_top_weight_labels_rate_the_top_of_a_pile_above_an_equally_flat_block_on_the_floor():
    """`top_weight`: Q grows with the height above the empty bin (an object on top carries nothing else), so of two
    equally flat boxes the taller one rates higher; at the bin's depth (0.15 m) Q is the paper's, and Q stays in [0, 1]."""
    low, high = _box(0.4, 0.0, 0.08, 0.08, 0.02), _box(0.6, 0.0, 0.08, 0.08, 0.08)
    maps = _maps(np.maximum(low, high))
    plain = heuristic_labels(maps, GRID.cell_size)
    top = heuristic_labels(maps, GRID.cell_size, config=LabelConfig(top_weight=10.0))
    on_low, on_high = _cell(0.4, 0.0), _cell(0.6, 0.0)
    assert plain.q[on_low] == pytest.approx(plain.q[on_high], abs=1e-3)
    assert top.q[on_high] > top.q[on_low] > 0
    assert top.q[on_high] / plain.q[on_high] == pytest.approx((1 + 10 * 0.08) / (1 + 10 * 0.15), rel=1e-3)
    assert (top.q == 0)[plain.q == 0].all() and top.q.max() <= 1.0
    with pytest.raises(ValueError, match="top_weight"):
        LabelConfig(top_weight=-1.0)
