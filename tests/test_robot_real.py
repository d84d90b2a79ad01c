"""The real cell's driver against STAND-INS of panda_py, panda_py.libfranka and pyrealsense2.

The stand-ins sit at the libraries' Python API boundary (the signatures of panda-python 1.1.1 and
pyrealsense2 2.59 as published on PyPI) and are put into `sys.modules`, so the driver's own lazy
imports load them. They record every call, so the tests check call sequences, that a refused grasp
moves nothing, and the error paths (reflex, lost communication, vacuum lost in transport, a hung
call), none of which may hang.
"""

from __future__ import annotations

import shutil
import sys
import threading
import types
from dataclasses import dataclass

import numpy as np
import pytest

from lerobot_uncgrasp.cell.grasp import CellTimeoutError, CommunicationLost, GraspRefused, RobotReflexError
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK, RAW_COLOR, RAW_DEPTH
from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig

CELL = load_cell()


# ----------------------------------------------------------------------------- stand-ins
class StandInError(RuntimeError):
    """What pybind11 turns libfranka's exceptions into: a RuntimeError carrying libfranka's message."""


@dataclass
class StandInPumpState:
    part_present: bool = False
    in_control_range: bool = False
    part_detached: bool = False
    vacuum: int = 0
    actual_power: int = 0


class StandInRobotMode:
    def __init__(self, name):
        self.name = name


class StandInRobotState:
    def __init__(self, mode="kIdle"):
        self.robot_mode = StandInRobotMode(mode)


class StandInArm:
    """Stand-in of panda_py.Panda: records calls; `failures[method] = [exception or None, ...]` scripts
    what the n-th call of a method does; `hang[method]` makes calls block until released."""

    def __init__(self, hostname, log):
        self.hostname = hostname
        self.log = log
        self.q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
        self.pose = np.eye(4)
        self.pose[:3, 3] = (0.5, 0.0, 0.3)
        self.failures: dict[str, list] = {}
        self.hang: dict[str, threading.Event] = {}
        self.mode = "kIdle"
        self.recover_fails = 0

    def _call(self, name, *args):
        self.log.append((name, args))
        if name in self.hang:
            self.hang[name].wait(30)
        script = self.failures.get(name)
        if script:
            exc = script.pop(0)
            if exc is not None:
                raise exc

    def set_default_behavior(self):
        self._call("set_default_behavior")

    def move_to_joint_position(self, positions, speed_factor=0.2, **kw):
        self._call("move_to_joint_position", np.asarray(positions).copy(), speed_factor)
        self.q = np.asarray(positions, dtype=float).copy()
        return True

    def move_to_pose(self, pose, speed_factor=0.2, **kw):
        self._call("move_to_pose", np.asarray(pose).copy(), speed_factor)
        self.pose = np.asarray(pose, dtype=float).copy()
        return True

    def get_pose(self):
        return self.pose.copy()

    def get_state(self):
        self._call("get_state")
        return StandInRobotState(self.mode)

    def get_joint_limits_lower(self):
        return np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])

    def get_joint_limits_upper(self):
        return np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])

    def raise_error(self):
        self._call("raise_error")

    def recover(self):
        self._call("recover")
        if self.recover_fails:
            self.recover_fails -= 1
            raise StandInError("libfranka: automatic error recovery failed")
        self.mode = "kIdle"

    def stop_controller(self):
        self.log.append(("stop_controller", ()))
        for ev in self.hang.values():
            ev.set()


class StandInPump:
    """Stand-in of panda_py.libfranka.VacuumGripper; `states` scripts successive read_once() results."""

    def __init__(self, address, log):
        self.log = log
        self.states: list[StandInPumpState] = []
        self.seal = True

    def vacuum(self, vacuum, timeout, profile=None):
        self.log.append(("vacuum", (vacuum, timeout.total_seconds(), profile)))
        return self.seal  # libfranka: False when no vacuum builds up within the timeout

    def drop_off(self, timeout):
        self.log.append(("drop_off", (timeout.total_seconds(),)))
        return True

    def stop(self):
        self.log.append(("pump_stop", ()))
        return True

    def read_once(self):
        self.log.append(("read_once", ()))
        return self.states.pop(0) if self.states else StandInPumpState()


def stand_in_ik(O_T_EE, q_init=None, q_7=0.785):
    """Stand-in of panda_py.ik: NaN beyond the Panda's reach (0.855 m), else a configuration that
    moves joint 1 towards the target's azimuth (enough for the limit checks)."""
    p = np.asarray(O_T_EE)[:3, 3]
    if np.linalg.norm(p - np.array([0, 0, 0.333])) > 0.855:
        return np.full(7, np.nan)
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.9, q_7])
    q[0] = np.arctan2(p[1], p[0])
    q[3] = -2.8 + 2.0 * np.clip(np.linalg.norm(p[:2]) / 0.855, 0, 1)
    return q


def make_panda_py(log):
    panda_py = types.ModuleType("panda_py")
    libfranka = types.ModuleType("panda_py.libfranka")
    panda_py.arms, panda_py.pumps = [], []

    def Panda(hostname, name="panda", realtime_config=None):
        arm = StandInArm(hostname, log)
        panda_py.arms.append(arm)
        return arm

    def VacuumGripper(address):
        pump = StandInPump(address, log)
        panda_py.pumps.append(pump)
        return pump

    panda_py.Panda, panda_py.ik, panda_py.libfranka = Panda, stand_in_ik, libfranka
    libfranka.VacuumGripper = VacuumGripper
    libfranka.VacuumGripperProductionSetupProfile = types.SimpleNamespace(kP0="kP0", kP1="kP1", kP2="kP2", kP3="kP3")
    return panda_py, libfranka


def make_pyrealsense2(box_height=0.05):
    """Stand-in of pyrealsense2: a D415 above the bin (cell.json's camera) seeing a flat floor with one box."""
    rs = types.ModuleType("pyrealsense2")
    cam = CELL.camera
    depth_scale = 0.001
    depth_m = np.full((cam.height, cam.width), CELL.camera.T_base_camera[2, 3], np.float32)
    depth_m[200:280, 280:360] -= box_height
    color = np.full((cam.height, cam.width, 3), 90, np.uint8)
    color[200:280, 280:360] = (200, 30, 30)
    rs.stream = types.SimpleNamespace(color="color", depth="depth")
    rs.format = types.SimpleNamespace(rgb8="rgb8", z16="z16")
    rs.camera_info = types.SimpleNamespace(name="name", serial_number="serial_number")
    rs.state = types.SimpleNamespace(started=False, enabled=[], stopped=False)

    class Frame:
        def __init__(self, data):
            self.data = data

        def get_data(self):
            return self.data

    class Frames:
        def get_color_frame(self):
            return Frame(color)

        def get_depth_frame(self):
            return Frame((depth_m / depth_scale).astype(np.uint16))

    class config:
        def enable_device(self, serial):
            rs.state.enabled.append(("device", serial))

        def enable_stream(self, *args):
            rs.state.enabled.append(args)

    class align:
        def __init__(self, to):
            assert to == "color"

        def process(self, frames):
            return frames

    class Intrinsics:
        width, height, fx, fy, ppx, ppy = cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy

    class Profile:
        def get_device(self):
            sensor = types.SimpleNamespace(get_depth_scale=lambda: depth_scale)
            return types.SimpleNamespace(first_depth_sensor=lambda: sensor)

        def get_stream(self, stream):
            vsp = types.SimpleNamespace(get_intrinsics=lambda: Intrinsics())
            return types.SimpleNamespace(as_video_stream_profile=lambda: vsp)

    class pipeline:
        def start(self, cfg):
            rs.state.started = True
            return Profile()

        def try_wait_for_frames(self, timeout_ms=5000):
            return True, Frames()

        def stop(self):
            rs.state.stopped = True

    class context:
        def query_devices(self):
            dev = types.SimpleNamespace(get_info=lambda key: {"name": "Intel RealSense D415", "serial_number": "123456"}[key])
            return [dev]

    rs.config, rs.align, rs.pipeline, rs.context = config, align, pipeline, context
    return rs


@pytest.fixture
def cell_dir(tmp_path):
    d = tmp_path / "cell"
    shutil.copytree(CELL.directory, d)
    return d


@pytest.fixture
def stand_ins(monkeypatch):
    log = []
    panda_py, libfranka = make_panda_py(log)
    rs = make_pyrealsense2()
    monkeypatch.setitem(sys.modules, "panda_py", panda_py)
    monkeypatch.setitem(sys.modules, "panda_py.libfranka", libfranka)
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
    return types.SimpleNamespace(log=log, panda_py=panda_py, rs=rs)


def make_robot(cell_dir, **kw):
    from lerobot_uncgrasp.robot.franka_suction_cell import FrankaSuctionCell

    cfg = FrankaSuctionCellConfig(cell=str(cell_dir), map_height=24, map_width=32, calibration_dir=cell_dir / "calib", **kw)
    return FrankaSuctionCell(cfg)


@pytest.fixture
def robot(cell_dir, stand_ins):
    r = make_robot(cell_dir)
    r.connect()
    stand_ins.log.clear()
    stand_ins.arm, stand_ins.pump = stand_ins.panda_py.arms[-1], stand_ins.panda_py.pumps[-1]
    yield r
    for ev in stand_ins.arm.hang.values():
        ev.set()
    if r.is_connected:
        r.disconnect()


def calls(log):
    return [name for name, _ in log if name not in ("get_state",)]


GOOD = {"x": 0.5, "y": 0.02, "z": 0.05, "alpha": 0.1, "beta": -0.1}


# ----------------------------------------------------------------------------- tests
def test_make_robot_from_config_finds_the_driver_without_hardware_libraries(cell_dir):
    from lerobot.robots.utils import make_robot_from_config

    robot = make_robot_from_config(FrankaSuctionCellConfig(cell=str(cell_dir), calibration_dir=cell_dir / "calib"))
    assert type(robot).__name__ == "FrankaSuctionCell" and not robot.is_connected
    assert set(robot.action_features) == {"x", "y", "z", "alpha", "beta"}
    assert robot.observation_features[OBS_HEIGHT] == (1, 96, 128)


def test_connect_without_real_extra_says_what_to_install(cell_dir, monkeypatch):
    monkeypatch.setitem(sys.modules, "panda_py", None)  # import fails like a missing package
    with pytest.raises(ImportError, match=r"\[real\]"):
        make_robot(cell_dir).connect()


def test_unreachable_arm_is_reported_clearly(cell_dir, stand_ins, monkeypatch):
    def refuse(hostname, name="panda", realtime_config=None):
        raise StandInError("libfranka: Connection timeout")

    monkeypatch.setattr(stand_ins.panda_py, "Panda", refuse)
    r = make_robot(cell_dir, robot_ip="10.9.9.9")
    with pytest.raises(CommunicationLost, match=r"10\.9\.9\.9.*FCI"):
        r.connect()
    assert not r.is_connected


def test_connect_configures_and_goes_to_observe_pose(cell_dir, stand_ins):
    r = make_robot(cell_dir, robot_ip="10.0.0.7")
    r.connect()
    arm = stand_ins.panda_py.arms[-1]
    assert arm.hostname == "10.0.0.7"
    assert calls(stand_ins.log) == ["set_default_behavior", "pump_stop", "move_to_joint_position"]
    np.testing.assert_allclose(arm.q, r.settings.observe_joints)
    assert ("color", 640, 480, "rgb8", 30) in stand_ins.rs.state.enabled and ("depth", 640, 480, "z16", 30) in stand_ins.rs.state.enabled
    assert ("device", "123456") in stand_ins.rs.state.enabled  # resolved from the camera's name
    assert not r.is_calibrated  # cell.json has no hand-eye record yet
    r.disconnect()
    assert stand_ins.rs.state.stopped and not r.is_connected


def test_observation_goes_through_the_shared_perception_path(robot):
    obs = robot.get_observation()
    assert obs[OBS_COLOR].shape == (24, 32, 3) and obs[OBS_COLOR].dtype == np.uint8
    assert obs[OBS_HEIGHT].shape == (1, 24, 32) and obs[OBS_MASK].shape == (1, 24, 32)
    assert obs[RAW_COLOR].shape == (480, 640, 3) and obs[RAW_DEPTH].shape == (480, 640)
    h = obs[OBS_HEIGHT][0][obs[OBS_MASK][0] > 0]
    assert h.max() == pytest.approx(0.05, abs=2e-3) and np.median(h) == pytest.approx(0.0, abs=2e-3)
    assert set(obs) == set(robot.observation_features)


def test_grasp_success_runs_the_whole_primitive_in_order(robot, stand_ins):
    stand_ins.pump.states = [StandInPumpState(part_present=True, in_control_range=True, vacuum=600)] * 2
    executed = robot.send_action(GOOD)
    assert executed == pytest.approx(GOOD)
    assert calls(stand_ins.log) == [
        "move_to_joint_position",  # pre-grasp
        "move_to_pose",  # straight approach to contact
        "vacuum",
        "move_to_pose",  # lift
        "read_once",
        "move_to_joint_position",  # place
        "read_once",
        "drop_off",
        "move_to_joint_position",  # observe
    ]
    out = robot.last_outcome
    assert out.success and out.reward == 1.0 and out.error is None and out.vacuum_mbar == 600
    assert [a for n, a in stand_ins.log if n == "vacuum"] == [(100, 1.0, "kP0")]  # robot.json: level, timeout, profile
    assert out.phases == ["pre_grasp", "contact", "vacuum_on", "lift", "place", "drop_off", "observe"]
    contact = [a for n, a in stand_ins.log if n == "move_to_pose"][0][0]
    # The cup axis (tool z) points along the approach direction of (alpha, beta).
    from lerobot_uncgrasp.cell.workspace import approach_from_angles

    d = approach_from_angles(np.float64(GOOD["alpha"]), np.float64(GOOD["beta"]))
    np.testing.assert_allclose(contact[:3, 2], d, atol=1e-9)
    np.testing.assert_allclose(contact[:3, 3], np.array([0.5, 0.02, 0.05]) + robot.settings.contact_push * d, atol=1e-9)


def test_array_action_is_accepted_and_no_seal_is_a_failure(robot, stand_ins):
    stand_ins.pump.seal = False
    robot.send_action(np.array([0.45, -0.05, 0.02, 0.0, 0.0], np.float32))
    out = robot.last_outcome
    assert not out.success and out.error is None and "vacuum_no_seal" in out.phases
    # Nothing on the cup after the lift: no transport, pump off, back to the observe pose.
    assert calls(stand_ins.log)[-4:] == ["move_to_pose", "read_once", "pump_stop", "move_to_joint_position"]
    assert out.phases[-3:] == ["lift", "pump_stop", "observe"] and out.note == "nothing held after the lift"


@pytest.mark.parametrize(
    "action, reason",
    [
        ({**GOOD, "x": 0.9}, "outside the workspace"),
        ({**GOOD, "z": 0.4}, "grasp_z_limits"),
        ({**GOOD, "alpha": 0.7, "beta": 0.3}, "max_tilt"),
        ({**GOOD, "y": float("nan")}, "non-finite"),
    ],
)
def test_refused_grasp_moves_nothing(robot, stand_ins, action, reason):
    with pytest.raises(GraspRefused, match=reason):
        robot.send_action(action)
    assert not [c for c in calls(stand_ins.log) if c.startswith("move") or c in ("vacuum", "drop_off")]
    assert robot.last_outcome.executed is False


def test_joint_limits_are_checked_before_any_motion(robot, stand_ins, monkeypatch):
    def ik_beyond_joint4(T, q_init=None, q_7=0.785):
        q = stand_in_ik(T, q_init, q_7)
        q[3] = -0.01  # joint 4's upper limit is -0.0698
        return q

    monkeypatch.setattr(stand_ins.panda_py, "ik", ik_beyond_joint4)
    with pytest.raises(GraspRefused, match="joint 4"):
        robot.send_action(GOOD)
    monkeypatch.setattr(stand_ins.panda_py, "ik", lambda T, q_init=None, q_7=0.785: np.full(7, np.nan))
    with pytest.raises(GraspRefused, match="inverse-kinematics.*4 cup yaws"):
        robot.send_action(GOOD)
    assert not [c for c in calls(stand_ins.log) if c.startswith("move")]


def test_another_cup_yaw_is_used_when_the_first_is_out_of_reach(robot, stand_ins, monkeypatch):
    def ik_refusing_tool_x_along_base_x(T, q_init=None, q_7=0.785):
        return np.full(7, np.nan) if T[0, 0] > 0.9 else stand_in_ik(T, q_init, q_7)

    monkeypatch.setattr(stand_ins.panda_py, "ik", ik_refusing_tool_x_along_base_x)
    stand_ins.pump.states = [StandInPumpState(part_present=True, in_control_range=True)] * 2
    robot.send_action(GOOD)
    assert robot.last_outcome.success
    contact = [a for n, a in stand_ins.log if n == "move_to_pose"][0][0]
    from lerobot_uncgrasp.cell.workspace import approach_from_angles

    np.testing.assert_allclose(contact[:3, 2], approach_from_angles(np.float64(GOOD["alpha"]), np.float64(GOOD["beta"])), atol=1e-9)
    assert contact[0, 0] <= 0.9  # the cup turned about its own axis


def test_vacuum_lost_in_transport_is_a_failure_not_an_error(robot, stand_ins):
    stand_ins.pump.states = [StandInPumpState(part_present=True, in_control_range=True), StandInPumpState()]
    robot.send_action(GOOD)
    out = robot.last_outcome
    assert out.part_present_after_lift and not out.success and out.vacuum_lost_in_transport and out.error is None
    assert "drop_off" not in calls(stand_ins.log) and calls(stand_ins.log)[-2:] == ["pump_stop", "move_to_joint_position"]


def test_reflex_at_contact_is_recovered_and_the_arm_retreats(robot, stand_ins):
    reflex = StandInError('libfranka: Move command aborted: motion aborted by reflex! ["cartesian_reflex"]')
    stand_ins.arm.failures["move_to_pose"] = [reflex]
    robot.send_action(GOOD)
    out = robot.last_outcome
    assert not out.success and "reflex" in out.error
    seq = calls(stand_ins.log)
    assert seq[:2] == ["move_to_joint_position", "move_to_pose"]
    assert seq[2:] == ["recover", "move_to_pose", "pump_stop", "move_to_joint_position"]  # retreat up, release, observe
    retreat = [a for n, a in stand_ins.log if n == "move_to_pose"][-1][0]
    assert retreat[2, 3] >= CELL.lift_height + CELL.bin_wall_height - 1e-9
    # The cell keeps working after the recovery.
    stand_ins.pump.states = [StandInPumpState(part_present=True, in_control_range=True)] * 2
    robot.send_action(GOOD)
    assert robot.last_outcome.success


def test_reflex_that_cannot_be_recovered_faults_the_cell(robot, stand_ins):
    stand_ins.arm.failures["move_to_pose"] = [StandInError("libfranka: motion aborted by reflex! [joint_reflex]")]
    stand_ins.arm.recover_fails = 5
    with pytest.raises(RobotReflexError, match="operator"):
        robot.send_action(GOOD)
    assert calls(stand_ins.log).count("recover") == robot.settings.recover_attempts
    with pytest.raises(Exception, match="faulted"):
        robot.send_action(GOOD)


def test_communication_loss_stops_the_pump_and_faults_the_cell(robot, stand_ins):
    lost = StandInError("libfranka: UDP receive: Timeout")
    stand_ins.arm.failures["move_to_joint_position"] = [None, lost]  # pre-grasp ok; the link goes before the place move
    stand_ins.arm.failures["recover"] = [StandInError("libfranka: Network: connection lost")]
    with pytest.raises(CommunicationLost, match="connect"):
        robot.send_action(GOOD)
    assert calls(stand_ins.log)[-1] == "pump_stop"
    assert robot.fault is not None


def test_a_hung_motion_times_out_and_stops_the_controller(cell_dir, stand_ins):
    settings = (cell_dir / "robot.json").read_text().replace('"motion_timeout_s": 20.0', '"motion_timeout_s": 1.0')
    (cell_dir / "robot.json").write_text(settings)
    r = make_robot(cell_dir)
    r.connect()
    arm = stand_ins.panda_py.arms[-1]
    arm.hang["move_to_pose"] = threading.Event()
    stand_ins.log.clear()
    r.send_action(GOOD)  # recovered: the watchdog stopped the controller, the retreat ran
    out = r.last_outcome
    assert "did not return within 1.0 s" in out.error and not out.success
    assert "stop_controller" in calls(stand_ins.log)
    r.disconnect()


def test_timeout_helper_raises_and_passes_errors_through():
    from lerobot_uncgrasp.robot.franka_suction_cell import run_with_timeout

    ev = threading.Event()
    with pytest.raises(CellTimeoutError):
        run_with_timeout(lambda: ev.wait(5), 0.05, "wait")
    ev.set()
    with pytest.raises(ZeroDivisionError):
        run_with_timeout(lambda: 1 / 0, 10.0, "divide")
    assert run_with_timeout(lambda: 3, 10.0, "three") == 3


def test_min_vacuum_threshold_turns_a_weak_hold_into_a_failure(cell_dir, stand_ins):
    settings = (cell_dir / "robot.json").read_text().replace('"min_vacuum_mbar": 0', '"min_vacuum_mbar": 400')
    (cell_dir / "robot.json").write_text(settings)
    r = make_robot(cell_dir)
    r.connect()
    weak = StandInPumpState(part_present=True, in_control_range=True, vacuum=250)
    stand_ins.panda_py.pumps[-1].states = [weak, weak]
    r.send_action(GOOD)
    assert not r.last_outcome.success and r.last_outcome.vacuum_lost_in_transport and r.last_outcome.vacuum_mbar == 250
    r.disconnect()
