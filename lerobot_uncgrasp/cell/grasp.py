"""The grasp primitive as data: the command, its safety checks, its waypoints and its outcome.

Shared by the real cell and its twin, so a pose the twin refuses the robot refuses too. A grasp
is one call: approach along the cup's direction, press, suck, lift, transport to the place pose,
read the vacuum, release. Poses are poses of the cup tip in the robot base frame; the cup's axis
(tool z) points along the approach direction `lerobot_uncgrasp.cell.workspace.approach_from_angles`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from lerobot_uncgrasp.cell.spec import CellSpec
from lerobot_uncgrasp.cell.workspace import approach_from_angles, tilt_of
from lerobot_uncgrasp.constants import ACTION, ACTION_NAMES

# Tool orientation for a straight-down approach: x along base x, z (the cup axis) pointing down.
R_DOWN = np.diag([1.0, -1.0, -1.0])


class CellError(RuntimeError):
    """The cell could not complete a command; the message says what happened and what was done."""


class GraspRefused(CellError, ValueError):
    """A commanded grasp failed a safety check before any motion; nothing moved."""


class RobotReflexError(CellError):
    """The arm stopped on a reflex (collision or limit) and could not be recovered automatically."""


class CommunicationLost(CellError):
    """The connection to the arm or the pump was lost; the cell needs an operator."""


class CellTimeoutError(CellError):
    """A blocking hardware call did not return within its timeout (it was stopped)."""


@dataclass(frozen=True)
class GraspCommand:
    """One grasp: a point (x, y, z) in the base frame [m] and the cup's tilt (alpha, beta) [rad]."""

    x: float
    y: float
    z: float
    alpha: float
    beta: float

    @classmethod
    def from_action(cls, action) -> GraspCommand:
        """From a dict with keys x, y, z, alpha, beta (LeRobot's `action_features`), a dict holding
        `action` (5,), or any (5,) array, tensor or sequence."""
        if isinstance(action, GraspCommand):
            return action
        if isinstance(action, Mapping):
            if all(k in action for k in ACTION_NAMES):
                values = [action[k] for k in ACTION_NAMES]
            elif ACTION in action:
                values = action[ACTION]
            else:
                raise ValueError(f"Grasp action needs keys {ACTION_NAMES} or {ACTION!r}, got {sorted(action)}")
        else:
            values = action
        if isinstance(values, torch.Tensor):
            values = values.detach().cpu().numpy()
        arr = np.asarray(values, dtype=np.float64).reshape(-1)
        if arr.shape != (len(ACTION_NAMES),):
            raise ValueError(f"Grasp action must hold {len(ACTION_NAMES)} values {ACTION_NAMES}, got shape {arr.shape}")
        return cls(*(float(v) for v in arr))

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z, self.alpha, self.beta], dtype=np.float32)

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in zip(ACTION_NAMES, (self.x, self.y, self.z, self.alpha, self.beta), strict=True)}


def check_grasp(cmd: GraspCommand, cell: CellSpec, maps=None, grid=None) -> None:
    """Raise `GraspRefused` unless the grasp point is inside the workspace, its height inside
    `cell.grasp_z_limits` and its tilt within `cell.max_tilt`; with the observed `maps`
    (TopDownMaps on `grid`, default `cell.grid`), also unless the point lies on the observed
    surface (`check_against_height_map`)."""
    values = (cmd.x, cmd.y, cmd.z, cmd.alpha, cmd.beta)
    if not all(math.isfinite(v) for v in values):
        raise GraspRefused(f"Refused grasp {cmd}: non-finite value")
    g = cell.grid
    if not g.contains(cmd.x, cmd.y):
        raise GraspRefused(
            f"Refused grasp at (x={cmd.x:.3f}, y={cmd.y:.3f}): outside the workspace "
            f"x [{g.x_min}, {g.x_max}], y [{g.y_min}, {g.y_max}]"
        )
    z_lo, z_hi = cell.grasp_z_limits
    if not z_lo <= cmd.z <= z_hi:
        raise GraspRefused(f"Refused grasp at z={cmd.z:.3f} m: outside grasp_z_limits [{z_lo}, {z_hi}]")
    tilt = float(tilt_of(np.float64(cmd.alpha), np.float64(cmd.beta)))
    if tilt > cell.max_tilt + 1e-9:
        raise GraspRefused(
            f"Refused grasp with tilt {math.degrees(tilt):.1f} deg (alpha={cmd.alpha:.3f}, beta={cmd.beta:.3f}): "
            f"above max_tilt {math.degrees(cell.max_tilt):.1f} deg"
        )
    if maps is not None:
        check_against_height_map(cmd, grid if grid is not None else cell.grid, maps.height, maps.mask)


def grasp_action_space(low, high, max_tilt: float):
    """The env's action space: a Box of (x, y, z, alpha, beta) whose `contains` and `sample` also keep
    the cup's combined tilt acos(cos(alpha) cos(beta)) within `max_tilt`, as `check_grasp` does.
    A plain Box of +-max_tilt per angle holds corners (0.6, 0.6) -> 0.80 rad that the cell refuses."""
    import gymnasium as gym

    class TiltLimitedBox(gym.spaces.Box):
        def __init__(self, low, high, max_tilt: float, **kwargs):
            super().__init__(low=low, high=high, **kwargs)
            self.max_tilt = float(max_tilt)

        def contains(self, x) -> bool:
            if not super().contains(x):
                return False
            a = np.asarray(x, dtype=np.float64).reshape(-1)
            return bool(tilt_of(a[3], a[4]) <= self.max_tilt + 1e-6)

        def sample(self, *args, **kwargs):
            a = super().sample(*args, **kwargs)
            for _ in range(64):  # rejection: about 3 in 4 draws of the square fall in the cone
                if tilt_of(np.float64(a[3]), np.float64(a[4])) <= self.max_tilt:
                    return a
                a = super().sample(*args, **kwargs)
            norm = float(np.hypot(a[3], a[4]))  # tilt <= |(alpha, beta)|: scaling onto the disc is inside the cone
            a[3:5] = (a[3:5] * (self.max_tilt / norm) * (1 - 1e-6)).astype(a.dtype)
            return a

        def __repr__(self) -> str:
            return f"TiltLimitedBox({self.low}, {self.high}, max_tilt={self.max_tilt})"

    return TiltLimitedBox(low, high, max_tilt, dtype=np.float32)


# How far a grasp point may lie from the observed surface: a few depth-noise sigmas of the D415 at
# the bin's distance and a map cell's slope, far below an object's height (a grasp 2 cm into or
# above the surface is not where the policy looked).
HEIGHT_TOLERANCE_M = 0.02


def check_against_height_map(cmd: GraspCommand, grid, height, mask, tolerance: float = HEIGHT_TOLERANCE_M) -> None:
    """Raise `GraspRefused` unless the grasp point lies on the observed surface: the map cell under
    (x, y) has valid depth and the observed height there (floor_z + height) is within `tolerance`
    of z. `grid` is the WorkspaceGrid of the maps; height and mask are (H, W) (or (1, H, W))."""
    height = np.asarray(height, dtype=np.float64).reshape(grid.shape)
    mask = np.asarray(mask).reshape(grid.shape) > 0.5
    if not all(math.isfinite(v) for v in (cmd.x, cmd.y, cmd.z)):
        raise GraspRefused(f"Refused grasp {cmd}: non-finite value")
    row, col = (int(math.floor(v + 0.5)) for v in grid.xy_to_pixel(cmd.x, cmd.y))  # the cell holding (x, y)
    row, col = min(max(row, 0), grid.height - 1), min(max(col, 0), grid.width - 1)
    if not mask[row, col] or not math.isfinite(height[row, col]):
        raise GraspRefused(
            f"Refused grasp at (x={cmd.x:.3f}, y={cmd.y:.3f}): no valid depth at map cell ({row}, {col}); "
            f"the cell grasps only where the camera saw a surface"
        )
    observed = grid.floor_z + float(height[row, col])
    if abs(cmd.z - observed) > tolerance:
        raise GraspRefused(
            f"Refused grasp at z={cmd.z:.3f} m: the observed surface at (x={cmd.x:.3f}, y={cmd.y:.3f}) is at "
            f"z={observed:.3f} m, {abs(cmd.z - observed) * 100:.1f} cm away (more than {tolerance * 100:.0f} cm)"
        )


def tool_rotation(alpha: float, beta: float, yaw: float = 0.0) -> np.ndarray:
    """(3, 3) rotation of the cup frame whose z axis is the approach direction for (alpha, beta),
    turned by `yaw` about that axis (free: the cup is rotationally symmetric)."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rx @ Ry @ R_DOWN @ Rz


def pose_matrix(position, rotation) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = position
    return T


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Scalar-last unit quaternion (x, y, z, w) of a rotation matrix (panda-py's convention)."""
    R = np.asarray(rotation, dtype=np.float64)
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = math.copysign(x, R[2, 1] - R[1, 2])
    y = math.copysign(y, R[0, 2] - R[2, 0])
    z = math.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class GraspPlan:
    """Cup-tip poses (4, 4) of one grasp, in the order they are visited."""

    pre_grasp: np.ndarray
    contact: np.ndarray
    lift: np.ndarray
    place: np.ndarray
    yaw: float = 0.0  # of the cup about its axis

    def named(self) -> list[tuple[str, np.ndarray]]:
        return [("pre_grasp", self.pre_grasp), ("contact", self.contact), ("lift", self.lift), ("place", self.place)]


def plan_grasp(cmd: GraspCommand, cell: CellSpec, approach_offset: float, contact_push: float, yaw: float = 0.0) -> GraspPlan:
    """Waypoints of the grasp primitive: start `approach_offset` back along the approach direction,
    press `contact_push` past the point, lift `cell.lift_height` straight up, go to `cell.place_pose`;
    the cup turned by `yaw` about its axis throughout."""
    d = approach_from_angles(np.float64(cmd.alpha), np.float64(cmd.beta))
    R = tool_rotation(cmd.alpha, cmd.beta, yaw)
    p = np.array([cmd.x, cmd.y, cmd.z])
    contact = p + contact_push * d
    lift = contact + np.array([0.0, 0.0, cell.lift_height])
    place = np.asarray(cell.place_pose, dtype=np.float64)
    if place.shape != (5,):
        raise ValueError(f"cell.place_pose must be (x, y, z, alpha, beta), got {cell.place_pose}")
    return GraspPlan(
        pre_grasp=pose_matrix(p - approach_offset * d, R),
        contact=pose_matrix(contact, R),
        lift=pose_matrix(lift, R),
        place=pose_matrix(place[:3], tool_rotation(place[3], place[4], yaw)),
        yaw=float(yaw),
    )


@dataclass
class GraspOutcome:
    """What one grasp did. `success` is the reward (vacuum still holding after lift and transport)."""

    command: GraspCommand
    success: bool = False
    executed: bool = False  # False when refused before any motion
    part_present_after_lift: bool = False
    part_present_after_transport: bool = False
    in_control_range_after_transport: bool = False
    vacuum_mbar: float = float("nan")
    vacuum_lost_in_transport: bool = False
    error: str | None = None  # what went wrong (reflex, timeout, ...), and that it was recovered
    note: str = ""  # why it failed when nothing went wrong (no seal, tore off, ...)
    phases: list[str] = field(default_factory=list)  # the phases reached, in order
    duration_s: float = 0.0
    # Twin-only: what the simulation knows and the hardware cannot see (left at their defaults by the cell).
    object_id: str | None = None  # the object the cup sealed on
    sealed: bool = False  # the rim-ray seal test passed where the lip came to rest
    tore_off: bool = False  # the seal broke under the lift's load
    seal: Any = None  # the twin's `sim.suction.SealResult`

    @property
    def reward(self) -> float:
        return 1.0 if self.success else 0.0

    @property
    def refused(self) -> bool:
        """Refused before any motion: nothing moved."""
        return not self.executed

    @property
    def reason(self) -> str:
        """Why the grasp ended as it did: the error if there was one, else the note."""
        return self.error or self.note

    def as_dict(self) -> dict:
        d = asdict(self)
        d["command"] = self.command.as_dict()
        d["reward"] = self.reward
        d["seal"] = getattr(self.seal, "reason", None)  # the twin's seal verdict, not its arrays
        return d
