"""The live view of grasp learning in Rerun, LeRobot's visualiser: `--display_data=true` on
`uncgrasp-record` and `uncgrasp-online`.

Per grasp attempt, on the `grasp` timeline (online also on `policy_step`, the learner step the
actor's weights are at):

    maps/color, maps/height              the top-down maps the policy saw (height in metres)
    maps/reward                          its predicted success Q (with the mean tilt), on a fixed 0..1 scale
    maps/ucb                             Q + delta * U, what UCB ranked (only while UCB explores, delta > 0)
    maps/uncertainty/{epistemic,aleatoric,total}
    maps/<each of those>/grasp           the chosen pixel with an arrow for the cup's tilt and "Q, V, tilt" as
                                         its label: yellow when chosen, green / red once the outcome is known
    grasp/{q,uncertainty,tilt_deg,ucb_delta,success}   the chosen grasp's numbers
    success_rate/{running,recent}        over every attempt of this view, and over the last RECENT
    events                               one line per attempt

The scalar maps are float16; pixels without valid depth are 0 there, which Rerun draws as no data.

Where it goes (`live_view_target`, resolved once per command): `display_ip` + `display_port` stream to a
Rerun viewer there (e.g. a laptop watching a headless robot PC: `rerun --port <port>` on it);
`display_path` saves a `.rrd` file; otherwise a viewer is spawned where there is a screen, and where
there is none ($DISPLAY and $WAYLAND_DISPLAY unset on Linux) the recording is saved to the command's
default path and the log says where. An existing file is never overwritten (the next free
`<stem>-<n>.rrd` is taken, so a resumed run or a restarted actor keeps the earlier part). Open a saved
recording with `rerun <file>.rrd`.

Why not LeRobot's `init_rerun` / `log_rerun_data` (`lerobot.utils.rerun_visualization`): init_rerun
always spawns a viewer or connects to one (no file, which a machine without a screen needs), on the
process-global recording, whose id the Ray actors of an online run (other processes) would not share;
log_rerun_data logs images as static, so a saved recording would keep only the last grasp's maps, and
it draws no grasp over them. Its `require_package` check and its viewer memory limit variable
(LEROBOT_RERUN_MEMORY_LIMIT) are reused. Rerun is imported only when a view is opened.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import uuid
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.cell.workspace import approach_from_angles, tilt_of
from lerobot_uncgrasp.perception.topdown import TopDownMaps
from lerobot_uncgrasp.policy.uncertainty import UNCERTAINTY_KINDS

logger = logging.getLogger(__name__)

APPLICATION_ID = "uncgrasp"
VIEWER_PORT = 9876  # the Rerun viewer's own default gRPC port
RECENT = 20  # attempts behind success_rate/recent
CHOSEN, SUCCEEDED, FAILED = (255, 210, 0), (40, 200, 60), (230, 40, 40)  # colours of the grasp marker


@dataclass(frozen=True)
class LiveViewTarget:
    """Where a live view goes: a `.rrd` file (`path`) or a viewer's gRPC address (`url`), with the
    recording id that makes the processes of one run (the online actors) one recording. Plain data,
    so the online driver can hand it to its Ray actors."""

    recording_id: str
    path: Path | None = None
    url: str | None = None
    entity_prefix: str = ""

    def for_actor(self, actor_id: int, num_actors: int) -> LiveViewTarget:
        """Actor `actor_id`'s share: with several actors its entities go under `actor<k>/`, and into a
        file of its own (`live.actor<k>.rrd`: one writer per file; opened together, `rerun live.actor*.rrd`,
        they are one recording, since they share its id)."""
        if num_actors == 1:
            return self
        path = None if self.path is None else self.path.with_name(f"{self.path.stem}.actor{actor_id}{self.path.suffix}")
        return replace(self, path=path, entity_prefix=f"actor{actor_id}/")


def check_display_args(display_path: str | None, display_ip: str | None, display_port: int | None) -> None:
    """A ValueError for display flags that do not make one target."""
    if (display_ip is None) != (display_port is None):
        raise ValueError("--display_ip and --display_port go together (the address of a running Rerun viewer)")
    if display_ip is not None and display_path:
        raise ValueError("Give either --display_path (save a .rrd file) or --display_ip/--display_port (stream to a viewer), not both")
    if display_port is not None and not 0 < int(display_port) < 65536:
        raise ValueError(f"--display_port must be a port number, got {display_port}")
    if display_path and Path(display_path).suffix != ".rrd":
        raise ValueError(f"--display_path names the Rerun recording to save and must end in .rrd, got {display_path!r}")


def has_screen() -> bool:
    """Whether a spawned viewer window could show (macOS and Windows: always; elsewhere an X or Wayland display)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def live_view_target(display_path: str | None, display_ip: str | None, display_port: int | None,
                     default_path: Path) -> LiveViewTarget:
    """Where this command's live view goes (see the module docs); spawns the viewer when that is the answer."""
    check_display_args(display_path, display_ip, display_port)
    recording_id = str(uuid.uuid4())
    if display_ip is not None:
        return LiveViewTarget(recording_id, url=f"rerun+http://{display_ip}:{int(display_port)}/proxy")
    if display_path:
        return LiveViewTarget(recording_id, path=Path(display_path))
    if has_screen():
        try:
            spawn_viewer(VIEWER_PORT)
            return LiveViewTarget(recording_id, url=f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy")
        except Exception as e:  # no viewer binary, no window: the recording still gets saved
            logger.warning("Could not start a Rerun viewer (%s: %s)", type(e).__name__, e)
    logger.warning("No Rerun viewer can be shown here (%s): the live view is saved to %s instead; open it "
                   "later with `rerun %s`, or give --display_path", "no screen" if not has_screen() else "spawn failed",
                   default_path, default_path)
    return LiveViewTarget(recording_id, path=Path(default_path))


def import_rerun():
    from lerobot.utils.import_utils import require_package

    require_package("rerun-sdk", extra="viz", import_name="rerun")  # a clear "pip install 'lerobot[viz]'" if missing
    import rerun

    return rerun


def spawn_viewer(port: int = VIEWER_PORT) -> None:
    """Start a Rerun viewer listening on `port` (Rerun reuses one already listening there)."""
    rr = import_rerun()
    # spawn() runs only for an enabled recording; this one connects nowhere (connect=False), the views do.
    rr.RecordingStream(APPLICATION_ID).spawn(port=port, connect=False,
                                             memory_limit=os.getenv("LEROBOT_RERUN_MEMORY_LIMIT", "10%"))


def unused_path(path: Path) -> Path:
    """`path`, or the first `<stem>-<n><suffix>` beside it that does not exist yet."""
    n = 0
    candidate = path
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return candidate


def _first(value, default: float = float("nan")) -> float:
    if value is None:
        return default
    flat = torch.as_tensor(value).reshape(-1)
    return float(flat[0]) if flat.numel() else default


class LiveView:
    """One process's live view: `log_decision` when the policy has chosen a grasp (before it runs, so a
    real cell's 10-20 s grasp shows what it is trying), `log_outcome` when its result is known, `close`
    at the end. The reward and uncertainty maps are the ones `select_action` ranked (`policy.last_maps`)."""

    def __init__(self, target: LiveViewTarget):
        rr = import_rerun()
        import rerun.blueprint as rrb

        self.rr, self.rrb, self.prefix = rr, rrb, target.entity_prefix
        self.recording = rr.RecordingStream(APPLICATION_ID, recording_id=target.recording_id)
        self.path: Path | None = None
        if target.path is not None:
            self.path = unused_path(Path(target.path))
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.recording.save(self.path)
        else:
            self.recording.connect_grpc(target.url)
        self.attempts = self.successes = 0
        self.recent: deque[bool] = deque(maxlen=RECENT)
        self.shown: list[str] = []  # the map names the blueprint lays out
        self.chosen: dict | None = None  # the grasp of the last log_decision, until its outcome

    def entity(self, path: str) -> str:
        return f"{self.prefix}{path}"

    def _set_time(self, step: int, policy_step: int | None) -> None:
        self.recording.set_time("grasp", sequence=int(step))
        if policy_step is not None:
            self.recording.set_time("policy_step", sequence=int(policy_step))

    def _scalar_map(self, values, valid: np.ndarray, colormap: str, value_range=None):
        arr = values.detach().float().cpu().numpy() if isinstance(values, torch.Tensor) else np.asarray(values, np.float32)
        keep = valid & np.isfinite(arr)
        arr = np.where(keep, arr, 0.0)
        if value_range is None:
            lo, hi = (float(arr[keep].min()), float(arr[keep].max())) if keep.any() else (0.0, 1.0)
            value_range = (lo, hi if hi > lo else lo + 1e-6)
        # Half precision: three significant digits are plenty to look at, and the recording is half the size.
        return self.rr.DepthImage(arr.astype(np.float16), meter=1.0, colormap=colormap, depth_range=value_range)

    def log_decision(self, policy, seen: TopDownMaps, selection: dict, action, step: int,
                     policy_step: int | None = None) -> None:
        """Right after `policy.select_action` on the maps `seen`: those maps, the policy's reward and
        uncertainty maps on them (its `last_maps`, the ones it ranked: no second inference) and the
        grasp it chose (`selection` = its `last_selection`, `action` = x, y, z, alpha, beta)."""
        rr = self.rr
        maps = getattr(policy, "last_maps", None) or {}
        self._set_time(step, policy_step)
        valid = np.asarray(seen.mask, dtype=bool)
        images = {"color": rr.Image(seen.color), "height": self._scalar_map(seen.height, valid, "viridis")}
        delta = _first(selection.get("delta"), 0.0)
        if "q" in maps:
            images["reward"] = self._scalar_map(maps["q"][0], valid, "turbo", (0.0, 1.0))
        if "q_ucb" in maps and delta > 0:
            images["ucb"] = self._scalar_map(maps["q_ucb"][0], valid, "turbo")
        for kind in UNCERTAINTY_KINDS:
            if f"v_{kind}" in maps:
                images[f"uncertainty/{kind}"] = self._scalar_map(maps[f"v_{kind}"][0], valid, "inferno")
        for name, image in images.items():
            self.recording.log(self.entity(f"maps/{name}"), image)

        row, col = (int(v) for v in torch.as_tensor(selection["pixel"]).reshape(-1)[:2].tolist())
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        alpha, beta = float(action[3]), float(action[4])
        approach = approach_from_angles(np.float64(alpha), np.float64(beta))
        # Map columns run along +x and rows along -y (cell.workspace), so the approach's horizontal part
        # (where the cup moves as it goes down) is (x, -y) in image coordinates; vertical: no arrow.
        height, width = valid.shape
        arrow = 0.25 * max(height, width) * np.array([approach[0], -approach[1]])
        q, v, tilt = _first(selection.get("q")), _first(selection.get("uncertainty")), math.degrees(tilt_of(alpha, beta))
        self.chosen = {"names": list(images), "center": [[col + 0.5, row + 0.5]], "arrow": [arrow.tolist()],
                       "label": f"Q {q:.2f}  V {v:.2g}  tilt {tilt:.0f} deg", "radius": max(1.0, 0.02 * max(height, width)),
                       "step": step, "policy_step": policy_step}
        self._log_marker(CHOSEN)
        for name, value in (("q", q), ("uncertainty", v), ("tilt_deg", tilt), ("ucb_delta", delta)):
            self.recording.log(self.entity(f"grasp/{name}"), rr.Scalars(value))
        self._send_blueprint(list(images))

    def _log_marker(self, color) -> None:
        c = self.chosen
        for name in c["names"]:
            self.recording.log(
                self.entity(f"maps/{name}/grasp"),
                self.rr.Points2D(c["center"], radii=c["radius"], colors=[color], labels=[c["label"]]),
                self.rr.Arrows2D(origins=c["center"], vectors=c["arrow"], colors=[color]),
            )

    def log_outcome(self, success: bool, error: bool = False, note: str = "") -> None:
        """The result of the grasp of the last `log_decision`, and the success rates with it."""
        rr = self.rr
        self.attempts += 1
        self.successes += int(bool(success))
        self.recent.append(bool(success))
        if self.chosen is not None:
            self._set_time(self.chosen["step"], self.chosen["policy_step"])  # the attempt's own moment
            self._log_marker(SUCCEEDED if success else FAILED)
        step = self.chosen["step"] if self.chosen is not None else self.attempts - 1
        self.recording.log(self.entity("grasp/success"), rr.Scalars(float(bool(success))))
        self.recording.log(self.entity("success_rate/running"), rr.Scalars(self.successes / self.attempts))
        self.recording.log(self.entity("success_rate/recent"), rr.Scalars(sum(self.recent) / len(self.recent)))
        outcome = "error" if error else ("success" if success else "failure")
        text = f"grasp {step}: {outcome} ({self.successes}/{self.attempts} so far){'; ' + note if note else ''}"
        self.recording.log(self.entity("events"), rr.TextLog(text, level="WARN" if error else "INFO"))
        self.chosen = None

    def _send_blueprint(self, names: list[str]) -> None:
        """One view per map, the success rates, the grasp's numbers and the events; again when a map
        appears (maps/ucb once UCB explores). Several actors' views share one recording and leave the
        layout to Rerun's own heuristics (one actor's blueprint would hide the others)."""
        if self.prefix or set(names) <= set(self.shown):
            return
        self.shown += [n for n in names if n not in self.shown]
        rrb = self.rrb
        views = [rrb.Spatial2DView(origin=f"maps/{n}", name=n) for n in self.shown]
        views += [rrb.TimeSeriesView(origin="success_rate", name="success rate"),
                  rrb.TimeSeriesView(origin="grasp", name="chosen grasp"),
                  rrb.TextLogView(origin="events", name="events")]
        self.recording.send_blueprint(rrb.Blueprint(rrb.Grid(*views)))

    def close(self) -> Path | None:
        """Flush and close; returns the file it saved to (None when it streamed to a viewer)."""
        try:
            self.recording.flush(timeout_sec=10.0)
        except Exception as e:  # a viewer that went away: what it got, it has
            logger.warning("The live view did not flush (%s: %s)", type(e).__name__, e)
        self.recording.disconnect()
        if self.path is not None:
            logger.info("Live view saved to %s (open it with: rerun %s)", self.path, self.path)
        return self.path
