"""The real cell as a LeRobot robot: Franka arm (panda-python), Schmalz cobot pump, RealSense D415.

panda_py and pyrealsense2 are imported on `connect()` only (optional extra `[real]`). Every
blocking hardware call runs under a watchdog (`robot.json`: motion_timeout_s, gripper_timeout_s),
so nothing hangs; libfranka errors are sorted into reflexes (recovered with
`Panda.recover()` where libfranka allows, then the arm retreats upward, releases and goes back to
the observe pose) and communication losses (the cell is marked faulted and needs `connect()` again).

The grasp primitive (one `send_action`):
  observe pose -> pre-grasp (joint move, IK-checked) -> contact (straight Cartesian approach, cup
  pressed `contact_push` past the point) -> vacuum on -> lift straight up -> read pump ->
  place pose (joint move) -> read pump: success = part_present (and in_control_range) -> drop_off
  -> observe pose (arm out of the camera's view).
"""

from __future__ import annotations

import importlib
import logging
import threading
import time
from datetime import timedelta

import numpy as np

from lerobot_uncgrasp.cell.grasp import (
    CellError,
    CellTimeoutError,
    CommunicationLost,
    GraspCommand,
    GraspOutcome,
    GraspPlan,
    GraspRefused,
    RobotReflexError,
    plan_grasp,
)
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.constants import OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.perception import project_to_grid
from lerobot_uncgrasp.robot.base import SuctionCellRobot
from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig
from lerobot_uncgrasp.robot.observation import maps_to_observation
from lerobot_uncgrasp.robot.realsense import AlignedRealSense
from lerobot_uncgrasp.robot.settings import load_robot_settings

logger = logging.getLogger(__name__)

_COMMUNICATION_WORDS = ("network", "communication", "connection", "udp", "tcp", "socket")


def import_real_drivers():
    """(panda_py, panda_py.libfranka), with a clear message when the `[real]` extra is missing."""
    try:
        return importlib.import_module("panda_py"), importlib.import_module("panda_py.libfranka")
    except ImportError as e:
        raise ImportError(
            "The real cell needs panda-python and pyrealsense2: pip install 'lerobot_policy_uncgrasp[real]' "
            "(pick the panda-python build matching your robot's libfranka version)"
        ) from e


def run_with_timeout(fn, timeout_s: float, what: str, on_timeout=None):
    """Run a blocking call in a worker thread; raise CellTimeoutError after `timeout_s` (calling
    `on_timeout` first, e.g. to stop the controller), re-raise whatever the call raised."""
    result: dict = {}

    def target():
        try:
            result["value"] = fn()
        except BaseException as e:  # handed to the caller's thread
            result["error"] = e

    worker = threading.Thread(target=target, name=f"cell:{what}", daemon=True)
    worker.start()
    worker.join(timeout_s)
    if worker.is_alive():
        if on_timeout is not None:
            stopper = threading.Thread(target=on_timeout, daemon=True)
            stopper.start()
            stopper.join(1.0)
        raise CellTimeoutError(f"{what} did not return within {timeout_s:.1f} s; the call was stopped")
    if "error" in result:
        raise result["error"]
    return result.get("value")


class FrankaSuctionCell(SuctionCellRobot):
    config_class = FrankaSuctionCellConfig
    name = "franka_suction_cell"

    def __init__(self, config: FrankaSuctionCellConfig):
        super().__init__(config)
        self.settings = load_robot_settings(self.cell.directory, config.settings_file)
        self.robot_ip = config.robot_ip or self.settings.robot_ip
        cam_cfg = next(iter(config.cameras.values()))
        if (cam_cfg.height, cam_cfg.width) != self.camera_shape:
            raise ValueError(
                f"Camera stream {cam_cfg.width}x{cam_cfg.height} differs from the calibrated intrinsics in "
                f"{self.cell.directory / 'cell.json'} ({self.cell.camera.width}x{self.cell.camera.height})"
            )
        self.camera = AlignedRealSense(cam_cfg, frame_timeout_s=self.settings.camera.frame_timeout_s)
        self.joint_limits = (np.asarray(self.settings.joint_limits_lower), np.asarray(self.settings.joint_limits_upper))
        self._panda_py = None
        self._libfranka = None
        self.panda = None
        self.pump = None
        self.fault: str | None = None

    # ------------------------------------------------------------------ connection
    @property
    def is_connected(self) -> bool:
        return self.panda is not None and self.pump is not None and self.camera.is_connected

    @property
    def is_calibrated(self) -> bool:
        """True once `uncgrasp-calibrate` has written a hand-eye calibration into cell.json."""
        return "hand_eye" in self.cell.raw

    def connect(self, calibrate: bool = True) -> None:
        self._panda_py, self._libfranka = import_real_drivers()
        s = self.settings
        try:
            self.panda = run_with_timeout(lambda: self._panda_py.Panda(self.robot_ip), s.motion_timeout_s, f"connect arm {self.robot_ip}")
            self.pump = run_with_timeout(
                lambda: self._libfranka.VacuumGripper(self.robot_ip), s.gripper_timeout_s, f"connect pump {self.robot_ip}"
            )
        except CellTimeoutError:
            self.panda = self.pump = None
            raise
        except Exception as e:  # libfranka's NetworkException / IncompatibleVersion arrive as RuntimeError
            self.panda = self.pump = None
            raise CommunicationLost(
                f"Could not connect to the cell at {self.robot_ip} ({e}): check the IP (robot.json or --robot.robot_ip), "
                f"that FCI is activated in Desk, and that panda-python matches the robot's libfranka version"
            ) from e
        self.camera.connect()
        self._check_intrinsics()
        if hasattr(self.panda, "get_joint_limits_lower"):  # panda-python >= 1.0 knows FER vs FR3 limits
            self.joint_limits = (np.asarray(self.panda.get_joint_limits_lower()), np.asarray(self.panda.get_joint_limits_upper()))
        self.fault = None
        if not self.is_calibrated:
            logger.warning(
                "%s has no hand-eye calibration in %s: run `uncgrasp-calibrate hand-eye --cell %s` (with calibrate=True "
                "this warning is all that happens: the calibration moves the arm through poses with a board mounted)",
                self, self.cell.directory / "cell.json", self.cell.name,
            )
        self.configure()

    def _check_intrinsics(self) -> None:
        intr = self.camera.intrinsics or {}
        cam = self.cell.camera
        off = max(abs(intr.get(k, getattr(cam, k)) - getattr(cam, k)) for k in ("fx", "fy", "cx", "cy"))
        if off > 2.0:
            logger.warning(
                "Camera intrinsics %s differ from cell.json (fx=%s fy=%s cx=%s cy=%s) by %.1f px: update cell.json",
                intr, cam.fx, cam.fy, cam.cx, cam.cy, off,
            )

    def configure(self) -> None:
        self._require_connected()
        self._guard(self.panda.set_default_behavior, self.settings.motion_timeout_s, "set default behaviour")
        self._pump_call(self.pump.stop, "stop pump")
        self._go_observe()

    def calibrate(self) -> None:
        """Hand-eye calibration with a ChArUco board on the flange; writes T_base_camera into cell.json."""
        from lerobot_uncgrasp.robot.calibrate import calibrate_hand_eye_on_robot

        calibrate_hand_eye_on_robot(self)
        self.cell = load_cell(self.cell.directory)

    # ------------------------------------------------------------------ what calibration drives
    # A small public API (robot.calibrate.HandEyeRobot) so calibration needs none of the internals.
    def move_to_joints(self, q, phase: str = "joint target") -> None:
        """Joint move at the transit speed, under the motion watchdog; CellError if it does not arrive."""
        self._require_connected()
        self._move_joints(np.asarray(q, dtype=np.float64), self.settings.speed_factor_transit, phase, None)

    def go_to_observe_pose(self) -> None:
        """Back to robot.json's observe pose (the arm out of the camera's view)."""
        self._require_connected()
        self._go_observe()

    def end_effector_pose(self) -> np.ndarray:
        """T_base_ee (4, 4) of the flange, read under the motion watchdog."""
        self._require_connected()
        return np.asarray(self._guard(self.panda.get_pose, self.settings.motion_timeout_s, "read pose"), dtype=np.float64)

    def read_camera(self) -> tuple[np.ndarray, np.ndarray]:
        """One aligned frame: color (h, w, 3) uint8 RGB, depth (h, w) float32 metres."""
        self._require_connected()
        return self.camera.read()

    def disconnect(self) -> None:
        errors = []
        if self.pump is not None:
            try:
                self._pump_call(self.pump.stop, "stop pump")
            except CellError as e:
                errors.append(str(e))
        self.camera.disconnect()
        self.panda = None
        self.pump = None
        if errors:
            logger.warning("Disconnected with errors: %s", "; ".join(errors))

    # ------------------------------------------------------------------ observation
    def get_observation(self) -> dict:
        self._require_connected()
        color, depth = self.camera.read()
        maps = project_to_grid(color, depth, self.cell.camera, self.grid)
        self.last_maps = maps
        if self.config.include_camera_frames:
            return maps_to_observation(maps, color, depth)
        return maps_to_observation(maps)

    def bin_clear(self, obs: dict) -> bool | None:
        """True when nothing stands out of the empty-bin height map (`uncgrasp-calibrate empty-bin`)
        by more than robot.json's clear_height over clear_min_area; None without that map."""
        empty = self._empty_bin_height()
        if empty is None:
            return None
        height = np.asarray(obs[OBS_HEIGHT], dtype=np.float32)[0]
        mask = np.asarray(obs[OBS_MASK])[0] > 0.5
        raised = mask & np.isfinite(empty) & (height - np.nan_to_num(empty) > self.settings.clear_height)
        return bool(raised.sum() * self.grid.cell_size**2 < self.settings.clear_min_area)

    def _empty_bin_height(self) -> np.ndarray | None:
        path = self.cell.empty_bin_height_path
        if path is None or not path.is_file():
            return None
        if getattr(self, "_empty_cache", (None, None))[0] != path:
            h = np.load(path)
            if h.shape != self.grid.shape:
                logger.warning("Empty-bin map %s is %s, the grid %s: re-record it with uncgrasp-calibrate empty-bin", path, h.shape, self.grid.shape)
                return None
            self._empty_cache = (path, h)
        return self._empty_cache[1]

    # ------------------------------------------------------------------ hardware calls
    def _stop_arm(self) -> None:
        try:
            self.panda.stop_controller()
        except Exception as e:  # best effort while something already went wrong
            logger.error("stop_controller failed: %s", e)

    def _robot_mode(self) -> str:
        try:
            mode = self.panda.get_state().robot_mode
            return getattr(mode, "name", str(mode))
        except Exception:
            return "unknown"

    def _classify(self, exc: BaseException, what: str) -> CellError:
        if isinstance(exc, CellError):
            return exc
        msg = str(exc)
        low = msg.lower()
        if "reflex" in low or self._robot_mode().endswith("kReflex"):
            return RobotReflexError(f"{what}: reflex ({msg})")
        if any(w in low for w in _COMMUNICATION_WORDS):
            return CommunicationLost(f"{what}: communication lost ({msg})")
        return CellError(f"{what} failed: {msg}")

    def _guard(self, fn, timeout_s: float, what: str):
        try:
            return run_with_timeout(fn, timeout_s, what, on_timeout=self._stop_arm)
        except Exception as e:
            raise self._classify(e, what) from e

    def _pump_call(self, fn, what: str):
        try:
            return run_with_timeout(fn, self.settings.gripper_timeout_s, what)
        except Exception as e:
            raise self._classify(e, what) from e

    def _move_pose(self, T: np.ndarray, speed: float, phase: str, out: GraspOutcome | None, must_arrive: bool = True) -> None:
        reached = self._guard(lambda: self.panda.move_to_pose(T, speed_factor=speed), self.settings.motion_timeout_s, f"move to {phase}")
        self._after_motion(reached, phase, out, must_arrive)

    def _move_joints(self, q: np.ndarray, speed: float, phase: str, out: GraspOutcome | None) -> None:
        reached = self._guard(
            lambda: self.panda.move_to_joint_position(np.asarray(q, dtype=np.float64), speed_factor=speed),
            self.settings.motion_timeout_s, f"move to {phase}",
        )
        self._after_motion(reached, phase, out, True)

    def _after_motion(self, reached, phase: str, out: GraspOutcome | None, must_arrive: bool) -> None:
        if out is not None:
            out.phases.append(phase)
        if reached is False:
            # panda-py controllers run asynchronously; a motion that did not arrive may carry an error.
            self._guard(self.panda.raise_error, self.settings.motion_timeout_s, f"move to {phase}")
            if must_arrive:
                raise CellError(f"move to {phase} ended away from its goal")
            logger.info("move to %s stopped before its goal (expected when pressing on an object)", phase)

    def _go_observe(self, out: GraspOutcome | None = None) -> None:
        self._move_joints(np.asarray(self.settings.observe_joints), self.settings.speed_factor_transit, "observe", out)

    # ------------------------------------------------------------------ grasp
    def _ik_chain(self, plan: GraspPlan) -> tuple[dict[str, np.ndarray], float]:
        """Joint configurations of every waypoint (IK chained from the current joints) and the
        smallest distance to a joint limit among them; GraspRefused when one is out of reach."""
        q = np.asarray(self.panda.q, dtype=np.float64)
        lo, hi = self.joint_limits
        m = self.settings.joint_limit_margin
        joints, clearance = {}, np.inf
        for phase, T in plan.named():
            q_next = np.asarray(self._panda_py.ik(T, q), dtype=np.float64).reshape(-1)
            if q_next.shape != (7,) or not np.all(np.isfinite(q_next)):
                raise GraspRefused(f"Refused grasp: no inverse-kinematics solution for the {phase} pose {T[:3, 3].round(3).tolist()}")
            bad = np.flatnonzero((q_next < lo + m) | (q_next > hi - m))
            if bad.size:
                j = int(bad[0])
                raise GraspRefused(
                    f"Refused grasp: the {phase} pose needs joint {j + 1} at {q_next[j]:.3f} rad, outside its limits "
                    f"[{lo[j]:.3f}, {hi[j]:.3f}] less a {m} rad margin"
                )
            joints[phase] = q_next
            clearance = min(clearance, float(np.min(np.minimum(q_next - lo, hi - q_next))))
            q = q_next
        return joints, clearance

    def _plan(self, cmd: GraspCommand) -> tuple[GraspPlan, dict[str, np.ndarray]]:
        """The reachable plan over robot.json's cup yaws that stays farthest from the joint limits."""
        s = self.settings
        best, first_refusal = None, None
        for yaw in s.tool_yaw_candidates:
            plan = plan_grasp(cmd, self.cell, s.approach_offset, s.contact_push, yaw)
            try:
                joints, clearance = self._ik_chain(plan)
            except GraspRefused as e:
                first_refusal = first_refusal or e
                continue
            if best is None or clearance > best[0] + 1e-9:
                best = (clearance, plan, joints)
        if best is None:
            raise GraspRefused(f"{first_refusal} (tried {len(s.tool_yaw_candidates)} cup yaws)") from first_refusal
        return best[1], best[2]

    def _check_reachable(self, cmd: GraspCommand) -> None:
        if self.fault is not None:
            raise CellError(f"{self} is faulted ({self.fault}); connect() again once the cell is safe")
        self._plan(cmd)

    def _execute_grasp(self, cmd: GraspCommand) -> GraspOutcome:
        s = self.settings
        plan, joints = self._plan(cmd)
        out = GraspOutcome(command=cmd, executed=True)
        t0 = time.monotonic()
        try:
            self._move_joints(joints["pre_grasp"], s.speed_factor_transit, "pre_grasp", out)
            self._move_pose(plan.contact, s.speed_factor_approach, "contact", out, must_arrive=False)
            self._vacuum_on(out)
            self._move_pose(plan.lift, s.speed_factor_approach, "lift", out)
            state = self._pump_call(self.pump.read_once, "read pump after lift")
            out.part_present_after_lift = bool(state.part_present)
            if not out.part_present_after_lift:  # nothing on the cup: no transport, straight back
                out.note = "nothing held after the lift"
                out.vacuum_mbar = float(state.vacuum)
                self._release(holding=False, out=out)
                self._go_observe(out)
                return out
            self._move_joints(joints["place"], s.speed_factor_transit, "place", out)
            state = self._pump_call(self.pump.read_once, "read pump after transport")
            out.part_present_after_transport = bool(state.part_present)
            out.in_control_range_after_transport = bool(state.in_control_range)
            out.vacuum_mbar = float(state.vacuum)
            out.success = (
                out.part_present_after_transport
                and (out.in_control_range_after_transport or not s.success_requires_control_range)
                and out.vacuum_mbar >= s.min_vacuum_mbar
            )
            out.vacuum_lost_in_transport = out.part_present_after_lift and not out.success
            if out.vacuum_lost_in_transport:
                logger.warning("Vacuum lost in transport (grasp at %s): counted as a failure", cmd)
            self._release(holding=out.part_present_after_transport, out=out)
            self._go_observe(out)
        except CommunicationLost as e:
            out.success = False
            out.error = str(e)
            self._handle_communication_loss(e, out)
        except CellError as e:  # reflex, timeout, motion that did not arrive: recover if libfranka allows
            out.success = False
            out.error = str(e)
            self._recover_and_retreat(e, out)
        finally:
            out.duration_s = time.monotonic() - t0
        return out

    def _vacuum_on(self, out: GraspOutcome) -> None:
        s = self.settings
        try:
            profile = getattr(self._libfranka.VacuumGripperProductionSetupProfile, s.vacuum_profile)
            sealed = self._pump_call(
                lambda: self.pump.vacuum(s.vacuum_level, timedelta(seconds=s.vacuum_timeout_s), profile), "vacuum on"
            )
        except CommunicationLost:
            raise
        except CellError as e:  # libfranka raises when no vacuum builds up: no seal, not a fault
            logger.info("No seal: %s", e)
            sealed = False
        out.phases.append("vacuum_on" if sealed else "vacuum_no_seal")

    def _release(self, holding: bool, out: GraspOutcome | None) -> None:
        s = self.settings
        if holding:
            try:
                self._pump_call(lambda: self.pump.drop_off(timedelta(seconds=s.drop_off_timeout_s)), "drop off")
                if out is not None:
                    out.phases.append("drop_off")
                return
            except CommunicationLost:
                raise
            except CellError as e:
                logger.warning("drop_off failed (%s); stopping the pump instead", e)
        self._pump_call(self.pump.stop, "stop pump")
        if out is not None:
            out.phases.append("pump_stop")

    def _recover_and_retreat(self, error: CellError, out: GraspOutcome) -> None:
        s = self.settings
        for attempt in range(1, s.recover_attempts + 1):
            try:
                self._guard(self.panda.recover, s.motion_timeout_s, "error recovery")
                break
            except CommunicationLost as e:
                self._fault_on_communication_loss(e)
            except CellError as e:
                logger.error("Recovery attempt %d/%d failed: %s", attempt, s.recover_attempts, e)
        else:
            self.fault = f"{error}; automatic recovery failed"
            raise RobotReflexError(
                f"{error}. Automatic error recovery failed {s.recover_attempts} times: the arm needs an operator "
                f"(check Desk, release the brakes/unlock), then connect() again"
            ) from error
        out.phases.append("recovered")
        self._retreat(error, out)

    def _retreat(self, error: CellError, out: GraspOutcome) -> None:
        """After a recovered error: straight up above the bin walls, release, back to the observe pose."""
        s = self.settings
        try:
            T = np.asarray(self.panda.get_pose(), dtype=np.float64).copy()
            T[2, 3] = max(T[2, 3], self.cell.grid.floor_z + self.cell.lift_height + self.cell.bin_wall_height)
            self._move_pose(T, s.speed_factor_approach, "retreat", out, must_arrive=False)
            self._release(holding=False, out=out)  # whatever is on the cup falls back into the bin
            self._go_observe(out)
        except CommunicationLost as e:
            self._fault_on_communication_loss(e)
        except CellError as e:
            self.fault = f"{error}; retreat after recovery failed: {e}"
            raise RobotReflexError(f"{error}. Recovered, but the retreat failed ({e}): the arm needs an operator") from e
        logger.warning("Recovered from: %s", error)

    def _handle_communication_loss(self, error: CommunicationLost, out: GraspOutcome) -> None:
        try:  # libfranka can recover a communication_constraints_violation; a lost link fails here too
            self._guard(self.panda.recover, self.settings.motion_timeout_s, "error recovery")
            self._guard(self.panda.get_state, self.settings.motion_timeout_s, "read state")
        except CellError:
            self._fault_on_communication_loss(error)
        out.phases.append("recovered")
        self._retreat(error, out)

    def _fault_on_communication_loss(self, error: CommunicationLost):
        self.fault = str(error)
        try:
            self._pump_call(self.pump.stop, "stop pump")
        except CellError as e:
            logger.error("Could not stop the pump either: %s", e)
        raise CommunicationLost(f"{error}. The cell is faulted: check the network and the arm, then connect() again") from error
