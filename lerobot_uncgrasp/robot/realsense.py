"""RealSense D415 color + depth aligned to color, configured by LeRobot's `RealSenseCameraConfig`.

Why not LeRobot's `RealSenseCamera` itself: it streams color and depth as two unregistered images
(no `rs.align`), and the D415's depth sensor sits about 15 mm beside its color sensor, so a
top-down projection of depth and color would be offset. This reader uses the same config, opens the
same streams, aligns depth to the color camera (whose intrinsics `cell.json` holds) and returns
depth in metres using the device's depth scale. pyrealsense2 is imported on `connect()` only.
"""

from __future__ import annotations

import importlib
import logging

import numpy as np
from lerobot.cameras.realsense import RealSenseCameraConfig

logger = logging.getLogger(__name__)


class AlignedRealSense:
    """Blocking reads of (color (h, w, 3) uint8 RGB, depth (h, w) float32 metres aligned to color)."""

    def __init__(self, config: RealSenseCameraConfig, frame_timeout_s: float = 2.0):
        if not config.use_depth:
            raise ValueError("The cell needs depth: set use_depth=True in the RealSenseCameraConfig")
        if None in (config.width, config.height, config.fps):
            raise ValueError("The cell camera needs width, height and fps set in its RealSenseCameraConfig")
        self.config = config
        self.frame_timeout_ms = int(frame_timeout_s * 1000)
        self._rs = None
        self._pipeline = None
        self._align = None
        self.depth_scale: float | None = None
        self.intrinsics: dict | None = None

    @property
    def is_connected(self) -> bool:
        return self._pipeline is not None

    def connect(self) -> None:
        rs = importlib.import_module("pyrealsense2")  # optional extra [real]
        cfg = self.config
        rs_config = rs.config()
        name = cfg.serial_number_or_name
        if name.isdigit():
            rs_config.enable_device(name)
        else:
            rs_config.enable_device(self._serial_from_name(rs, name))
        rs_config.enable_stream(rs.stream.color, cfg.width, cfg.height, rs.format.rgb8, cfg.fps)
        rs_config.enable_stream(rs.stream.depth, cfg.width, cfg.height, rs.format.z16, cfg.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(rs_config)
        except RuntimeError as e:
            raise ConnectionError(f"Could not start the RealSense pipeline for {name!r}: {e}") from e
        self._rs, self._pipeline = rs, pipeline
        self._align = rs.align(rs.stream.color)
        self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = {"width": intr.width, "height": intr.height, "fx": intr.fx, "fy": intr.fy, "cx": intr.ppx, "cy": intr.ppy}
        for _ in range(max(1, int(cfg.warmup_s * cfg.fps))):  # let auto-exposure settle
            self.read()
        logger.info("RealSense %s connected, depth scale %.5f m, intrinsics %s", name, self.depth_scale, self.intrinsics)

    @staticmethod
    def _serial_from_name(rs, name: str) -> str:
        found = [
            (d.get_info(rs.camera_info.name), d.get_info(rs.camera_info.serial_number)) for d in rs.context().query_devices()
        ]
        matches = [serial for dev_name, serial in found if dev_name == name]
        if len(matches) != 1:
            raise ConnectionError(f"Need exactly one RealSense named {name!r}, found {found or 'none'}; give its serial number")
        return matches[0]

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        if self._pipeline is None:
            raise ConnectionError("RealSense is not connected")
        ok, frames = self._pipeline.try_wait_for_frames(self.frame_timeout_ms)
        if not ok:
            raise TimeoutError(f"No RealSense frame within {self.frame_timeout_ms} ms")
        frames = self._align.process(frames)
        color = np.asanyarray(frames.get_color_frame().get_data())
        depth_raw = np.asanyarray(frames.get_depth_frame().get_data())
        if color.shape[:2] != depth_raw.shape:
            raise RuntimeError(f"Aligned RealSense frames disagree: color {color.shape}, depth {depth_raw.shape}")
        return np.ascontiguousarray(color, dtype=np.uint8), depth_raw.astype(np.float32) * np.float32(self.depth_scale)

    def disconnect(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            finally:
                self._pipeline = None
                self._align = None
