"""Configuration of the `uncgrasp` policy: an ensemble of ConvSAC agents with MV or QR critics.

Every hyper-parameter is named once here; the names are CLI flags (`--policy.critic=qr`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig

from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.constants import ACTION, OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.policy.uncertainty import UCB_SCALES, UCB_SCHEDULES, UNCERTAINTY_KINDS

LR_SCHEDULES = ("constant", "cosine")

CRITICS = ("mv", "qr")
EXPLORATIONS = ("sac", "ucb")
BOOTSTRAPS = ("poisson", "bernoulli", "none")
PICK_CENTRING_TILTS = ("moved", "ranked", "critic")
MAP_KEYS = (OBS_COLOR, OBS_HEIGHT, OBS_MASK)
MAP_CHANNELS = {OBS_COLOR: 3, OBS_HEIGHT: 1, OBS_MASK: 1}
ACTION_DIM = 5  # x, y, z, alpha, beta

logger = logging.getLogger(__name__)


@PreTrainedConfig.register_subclass("uncgrasp")
@dataclass
class UncGraspConfig(PreTrainedConfig):
    """Ensemble ConvSAC for suction grasping on a metric top-down grid.

    Inputs (per sample): OBS_COLOR (3, H, W) in [0, 1], OBS_HEIGHT (1, H, W) metres above the
    floor, OBS_MASK (1, H, W) 0/1; normals are computed from the height map inside the model.
    Output: ACTION (5,) = x, y, z [m, base frame], alpha, beta [rad].
    """

    # Ensemble and critic.
    critic: str = "mv"  # "mv" (Gaussian mean-variance heads) or "qr" (quantile heads)
    ensemble_size: int = 3  # N agents, no shared weights
    num_quantiles: int = 10  # K, for critic="qr"
    huber_kappa: float = 1.0  # threshold of the quantile Huber loss
    min_variance: float = 1e-4  # floor of the mv variance head (keeps the NLL finite)
    # beta-NLL (Seitzer et al., ICLR 2022): the mv loss is weighted per pixel by var**beta (no gradient
    # through the weight). 0 is the plain Gaussian NLL, whose mean gradient (q - target) / var lets
    # the mean stall where the variance is high; 1 gives the mean the gradient of a squared error.
    nll_beta: float = 0.5

    # Exploration: the only place it is set (`--policy.exploration=ucb --policy.uncertainty=total`
    # for lerobot-train, uncgrasp-online and uncgrasp-record alike). It applies when a caller asks
    # select_action to explore (the online actors, the recorder; `--explore=false` there acts
    # greedily); evaluation is greedy. It also picks the actor objective: "sac" trains on
    # reparameterised samples with the entropy bonus (the baseline), "ucb" maximises Q at the mean
    # action A_mu, the action UCB executes.
    exploration: str = "ucb"  # "ucb" (argmax Q + delta * V) or "sac" (sample the Gaussian policy)
    uncertainty: str = "epistemic"  # V for UCB: "epistemic", "aleatoric" or "total"
    ucb_ratio: float = 1.0  # delta
    # What delta multiplies: "std" (sqrt(V), in Q's units: Q + delta * sigma, the usual UCB) or "variance"
    # (V, the paper's Eq. 3.12 as written). Measured on the offline MV 48x64 checkpoint (4000 steps), 50
    # decisions on held-out hard bins, delta = 1: with V UCB changed 18 percent of the choices, to the 2nd best
    # pixel (the bonus varies by 0.008 over the 10 best pixels, half their Q gap of 0.017: a tie-breaker);
    # with sqrt(V) 62 percent, to a median Q rank of 2 at 0.010 Q given up (docs/results/ucb_scale/report.md).
    ucb_scale: str = "std"
    # Where the cup lands, the pick: > 0 ranks each pixel by the lowest score within this many cells
    # (a square window; invalid depth counts as the map's lowest score), so the pick keeps away from
    # the edges where one cell decides whether the rim overhangs. 0: the pixel's own score (the paper).
    # Measured worse: 2 cells took the offline 96x128 policy from 36.6 to 24.4 percent success on the held-out
    # hard bins, with more rims over an edge (docs/results/online_frames/report.md); 1 cell: -1.0 +- 3.4 points on
    # the 60 held-out hard scenes, again with more (docs/results/greedy_rotations).
    pick_erosion: int = 0
    # A grasp that left the bin unchanged around it failed, and a frozen policy would send the same grasp
    # again to the same heights. > 0 [m]: when no height within this radius of the last pick changed by
    # more than `retry_min_height_change` [m] since that pick (and depth there is still seen), the disc is
    # excluded until `reset()` (the next bin). The policy sees this from its own observations, so it acts
    # the same under lerobot-eval, the online actor and the real cell. 0: the paper's memoryless greedy pick.
    # Measured: the offline 96x128 policy spent 246 of its 500 greedy attempts within a cup radius of an
    # earlier failure (9.8 percent of them held); a cup radius (15 mm) took it from 36.6 to 43.4 percent success on the
    # held-out hard bins (docs/results/offline_labels/report.md).
    retry_exclusion_radius: float = 0.015
    retry_min_height_change: float = 0.005
    # > 0 [m]: for greedy decisions a pick also counts as failed (its disc excluded, and counted toward
    # `retry_area_radius`) where the mean height of the disc fell by less than this: the object did not leave,
    # though something in the disc moved (a block that tore off fell back, a neighbour was pushed). Measured on
    # the offline MV policy's 444 attempts on the 20 validation scenes: "nothing moved" saw 160 of the 227
    # failures; a mean drop under 0.02 m sees 222 of them and 6 of the 217 held grasps, which lower their disc
    # by 36 mm or more in 90 percent of cases. Measured not to pay: 0.01 / 0.02 m raised success by 2.0 / 2.2 points
    # and lowered clearing by 1.5 / 1.8 on those scenes, as more episodes end on the stop rule with objects left
    # (docs/results/failure_memory). 0: only "nothing moved".
    retry_min_drop: float = 0.0
    # > 0: where `retry_area_failures` grasps of an episode failed within this radius [m] of each other, the
    # whole disc of this radius around the last of them is excluded too, until `reset()`: a spot that failed
    # twice is an object that does not hold there. Measured on the offline policy's attempts with the 15 mm
    # memory: after one failure within about two cup radii 26 percent held, after two or more 10 percent, elsewhere 60 percent. 0.045
    # (three cup radii), chosen on validation scenes, lifts the offline MV policy from 48.8 to 53.1 percent success
    # on the held-out hard bins with the stop rule, sac by 4 points, and leaves the UCB-trained policies level
    # (docs/results/retry_area). Greedy decisions only, as `min_grasp_q`: every online run learned without it.
    # 0: only the `retry_exclusion_radius` disc of each failure (which this needs > 0).
    retry_area_radius: float = 0.045
    retry_area_failures: int = 2
    # > 0: a greedy decision (evaluation, deployment) makes no grasp when the best candidate's Q is below
    # this: the bin looks empty or ungraspable to the critic, as the heuristic labels stop where they rate
    # nothing above 0. Exploring actors ignore it, since exploring is how a critic learns what it rates low
    # (and every online run was measured learning without it). 0: always grasp the argmax until the attempt
    # limit (the paper's policy, and a net whose Q is not yet trained on labels). 0.1, chosen on validation
    # scenes by a rule fixed beforehand, lifts the offline policy from 43.4 to 48.8 percent success on the held-out
    # hard bins at the same clearing, and every epistemic-adaptive run by 2-11 points at 0-3 points of
    # clearing; 0.2 trades clearing for success (docs/results/stop_rule). The offline recipes
    # (configs/offline_{mv,qr}.json, so the online runs from them) and the four headline 96x128
    # checkpoints in pretrained/ set 0.1.
    min_grasp_q: float = 0.0
    # > 0: an exploring decision (an online actor) makes no grasp, and the actor takes a new bin, when the best
    # exploration score on the map (Q + delta * V for ucb, the sampled actions' Q for sac) is below this: not
    # even the optimist sees anything worth a try. Replayed on the twin, epistemic adaptive's training grasps
    # aimed at no object at all in 100-120 of its 500 attempts (mean Q 0.013, bonus 0.01), in streaks of up to
    # 17 at a bin's end, where only clear objects were left (docs/results/training_grasps). At 0.1 those fall to
    # 5-14 and the training grasps hold 1 in 2 against 2 in 5, but greedy evaluation is level (-0.9 +- 2.0
    # points of success over three seeds). 0: explore until the bin is clear or out of attempts (the paper's actor).
    min_explore_score: float = 0.0
    # > 0: a greedy decision ranks the pixels by Q - kappa * sigma, sigma the agents' disagreement (the square
    # root of v_epistemic), instead of by Q: the argmax of an imperfect critic lands where it overestimates
    # most, and the agents disagree most there. Exploring actors ignore it (they add the UCB bonus instead).
    # Measured not to pay: on the offline MV policy (validation scenes) kappa 0.25 / 0.5 / 1 / 2 changed success by
    # +1.8 / +0.8 / -2.0 / -1.2 points, each inside the noise (docs/results/failure_memory).
    # 0: argmax Q (the paper's greedy pick).
    greedy_lcb_ratio: float = 0.0
    # > 1: a greedy decision ranks the pixels by Q averaged over the maps turned by quarter turns (2: 0 and 180
    # degrees; 4: all four), each Q map turned back: test-time augmentation with the rigid motions the critic
    # was trained under, which averages out the part of its error that does not turn with the scene. The
    # executed tilt is still the unturned maps'. Exploring actors ignore it. Measured within the noise on the 60
    # held-out hard scenes: 2 / 4 turns +2.1 / +0.8 points of success (± 3.7) on the offline MV policy, 2 turns
    # +0.8 ± 3.3 on the shipped online one (docs/results/greedy_rotations). 1: the paper's one pass.
    greedy_rotations: int = 1
    # > 0 [m]: a greedy decision moves its pick to the middle of the pick's surface, as the twin's oracle centres
    # its own grasps (`perception.surface_centred_pixels`): to the cell nearest the centroid of the cells within
    # this radius that lie on the pick's surface (4-connected to it, no height step above
    # `pick_centring_max_step` [m]). The grasp is read at the moved cell: its height, A_mu and Q. A learned
    # pick lands one or two cells from a face's edge, where the lip overhangs: on the 20 validation scenes 31-35
    # in 100 of the learned policies' block picks found no seal, against 15 for the heuristic labels
    # (docs/results/block_geometry, docs/results/pick_centring). Exploring actors ignore it unless
    # `pick_centring_when_exploring` (the online runs before session 25 learned without it).
    # 0: the argmax pixel itself (the paper).
    pick_centring_radius: float = 0.0
    pick_centring_max_step: float = 0.008
    pick_centring_when_exploring: bool = False
    # Which tilt the moved grasp executes: "moved" (A_mu at the moved cell), "ranked" (A_mu at the ranked pixel) or
    # "critic" (of those two, the one the ensemble's Q rates higher at the moved cell). On a clear object's speckled
    # heights the actor's tilt one cell away is not the one it chose: the moved cell's tilt cost the transparent
    # grasps 6-24 points of their held share on two checkpoints, and "ranked" wins them back but gives back part of
    # the blocks; "critic" held level with "moved" on the 14k pair, +0.4 points of success (± 3.0 each), on the 60
    # held-out hard scenes (docs/results/pick_centring, section 6).
    pick_centring_tilt: str = "moved"
    ucb_schedule: str = "fixed"  # "fixed" or "cosine" (ucb_ratio -> 0 over ucb_schedule_steps online steps)
    ucb_schedule_steps: int = 3000  # online learner steps (uncgrasp-online) or attempts (uncgrasp-record)

    # Optimisation. LeRobot's trainer takes the batch size from --batch_size (the paper: 12). The
    # paper's 1e-4 fits the labels too slowly for this network: after 4000 steps its critic's best Q was
    # 0.36 where the labels' best is 0.92, and its greedy pick scored below the labels; at 1e-3 the
    # pick reaches 0.92 of the labels' best in 800 steps (docs/results/offline_fit/report.md).
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    temperature_lr: float = 1e-4
    adam_betas: tuple[float, float] = (0.9, 0.999)
    adam_eps: float = 1e-8
    weight_decay: float = 0.0
    grad_clip_norm: float = 10.0
    # `lerobot-train`'s schedule of every group's learning rate: "constant", or "cosine" (annealed to zero
    # over the run's steps). Measured with augment_quarter_turns, 4000 steps: the critic's peak bias halved but
    # the policy scored 41.6 percent against 43.4 percent on the held-out hard bins (docs/results/offline_labels/report.md).
    lr_schedule: str = "constant"

    # SAC actor: a tanh-squashed Gaussian per pixel, mean bounded by max_tilt.
    max_tilt: float = 0.6  # [rad], cell.json "max_tilt"
    log_std_min: float = -5.0
    log_std_max: float = 0.0
    temperature_init: float = 0.01  # entropy coefficient (exploration="sac" only)
    learn_temperature: bool = False  # tune it towards target_entropy
    target_entropy: float | None = None  # None: -2 (the number of orientation dimensions)
    # Weight of the behaviour-cloning term (squared error in rad^2) towards target.action on dense
    # data: the critic only ever sees the target action there, so its slope in the action is
    # extrapolation and the actor would exploit it (TD3+BC's argument); on a toy problem weight 1
    # let the tilt drift 0.15 rad off the target, weight 10 about 0.08 rad.
    bc_weight: float = 10.0

    # Bootstrap: each agent sees its own resampling of every batch ("bootstrap.weights" (B, N) in
    # the batch overrides it).
    bootstrap: str = "poisson"  # "poisson" (Poisson(1) weights), "bernoulli" (keep w.p. bootstrap_prob), "none"
    bootstrap_prob: float = 0.5

    # The metric map: defaults equal robots/franka_suction_cell/cell.json.
    map_height: int = 96
    map_width: int = 128
    x_min: float = 0.30
    x_max: float = 0.70
    y_min: float = -0.15
    y_max: float = 0.15
    floor_z: float = 0.0

    # Input scaling and normals.
    height_scale: float = 0.1  # [m]: the network sees height / height_scale
    normals_smoothing: int = 1  # radius passed to perception.normals_from_height

    # Networks (per agent: an actor trunk and a critic trunk, U-shaped FCNs). Two stride-2 levels and two
    # residual blocks see 26 cells (+2 for the normals) around a pixel: 2.7 cup diameters at 96x128, which
    # the heuristic labels' disc and its surroundings fit in. The former [16, 32, 48, 64] trunk saw 54
    # cells, the whole 48x64 map, so no crop could make its steps cheaper, and it fitted the labels no
    # better (docs/results/trunk/report.md).
    trunk_channels: list[int] = field(default_factory=lambda: [16, 32, 48])  # per level, level i at stride 2^i
    trunk_blocks: int = 2  # residual blocks at the coarsest level
    head_hidden: int = 32  # width of the per-pixel (1x1) heads

    # Training cost (training semantics unchanged by the first). On grasp transitions only the executed
    # pixel carries a loss: `local_transition_loss` runs the networks on crops of their receptive field
    # around it and decodes the full-resolution level at that pixel only (the same loss and gradients;
    # false: the full-map path). `dense_crop` = [rows, cols] trains dense batches on one random crop per
    # sample (after augmentation, which it makes cheaper too) instead of the whole map; null: the whole map.
    # A map not larger than the crop is used whole (so 48x64 maps train on the whole map).
    local_transition_loss: bool = True
    dense_crop: list[int] | None = field(default_factory=lambda: [64, 64])

    # Augmentation of dense batches (lerobot_uncgrasp.policy.augmentation reads these names).
    augmentation: bool = True
    augment_max_rotation: float = 3.141592653589793  # [rad]
    augment_max_translation: float = 8.0  # [cells]
    augment_color_jitter: float = 0.2
    # Rotations by multiples of pi/2 (within augment_max_rotation) and whole-cell translations only: no
    # interpolation, so the network trains on maps as sharp as those it sees at test time. Measured no better
    # (with lr_schedule="cosine": docs/results/offline_labels/report.md), so off.
    augment_quarter_turns: bool = False
    # Augment grasp transitions as well (online learner steps): the maps, the executed cell and the
    # executed (alpha, beta) turn and shift together, so one grasp teaches the critic in every
    # orientation of its scene, as the paper does online. Off: each transition is seen as recorded (one run with
    # it: -1.2 ± 4.7 points against the same run without, docs/results/online_learning).
    augment_transitions: bool = False
    # A grasp's outcome taught to the cup's neighbourhood as well (online learner steps): every cell within
    # `outcome_disc_radius` [m] of the executed one, on the same surface (height within
    # `outcome_disc_max_step` [m] of the executed cell's), takes the executed (alpha, beta) and the outcome,
    # the disc's cells weighted equally and summing to one transition. A failed grasp then lowers Q on the
    # patch it failed on, not at one cell beside which the argmax lands next. Measured at 1 cm in one run:
    # 11.4 ± 3.3 points of success below the same run without it (docs/results/online_learning).
    # 0: the executed cell only (the paper). Needs local_transition_loss.
    outcome_disc_radius: float = 0.0
    outcome_disc_max_step: float = 0.005

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    def __post_init__(self):
        super().__post_init__()
        _check_choice("critic", self.critic, CRITICS)
        _check_choice("exploration", self.exploration, EXPLORATIONS)
        _check_choice("uncertainty", self.uncertainty, UNCERTAINTY_KINDS)
        _check_choice("ucb_schedule", self.ucb_schedule, UCB_SCHEDULES)
        _check_choice("ucb_scale", self.ucb_scale, UCB_SCALES)
        _check_choice("bootstrap", self.bootstrap, BOOTSTRAPS)
        if self.ensemble_size < 1:
            raise ValueError(f"ensemble_size must be >= 1, got {self.ensemble_size}")
        if self.critic == "qr" and self.num_quantiles < 2:
            raise ValueError(f"critic='qr' needs num_quantiles >= 2, got {self.num_quantiles}")
        if self.ucb_ratio < 0:
            raise ValueError(f"ucb_ratio (delta) must be >= 0, got {self.ucb_ratio}")
        if self.ucb_schedule == "cosine" and self.ucb_schedule_steps < 1:
            raise ValueError(f"ucb_schedule='cosine' needs ucb_schedule_steps >= 1, got {self.ucb_schedule_steps}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        if not 0.0 <= self.nll_beta <= 1.0:
            raise ValueError(f"nll_beta must lie in [0, 1] (0: plain Gaussian NLL, 1: squared-error mean gradient), got {self.nll_beta}")
        for name in ("actor_lr", "critic_lr", "temperature_lr", "max_tilt", "height_scale", "min_variance", "huber_kappa", "temperature_init"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.log_std_min >= self.log_std_max:
            raise ValueError(f"log_std_min ({self.log_std_min}) must be < log_std_max ({self.log_std_max})")
        if not 0 < self.bootstrap_prob <= 1:
            raise ValueError(f"bootstrap_prob must be in (0, 1], got {self.bootstrap_prob}")
        if self.bc_weight < 0:
            raise ValueError(f"bc_weight must be >= 0, got {self.bc_weight}")
        if not (math.isfinite(self.retry_min_drop) and self.retry_min_drop >= 0):
            raise ValueError(f"retry_min_drop must be a finite length >= 0 [m], got {self.retry_min_drop}")
        if not (math.isfinite(self.greedy_lcb_ratio) and self.greedy_lcb_ratio >= 0):
            raise ValueError(f"greedy_lcb_ratio must be a finite number >= 0, got {self.greedy_lcb_ratio}")
        if not 0.0 <= self.min_grasp_q < 1.0:
            raise ValueError(f"min_grasp_q must lie in [0, 1), got {self.min_grasp_q}")
        if not 0.0 <= self.min_explore_score < 1.0:
            raise ValueError(f"min_explore_score must lie in [0, 1), got {self.min_explore_score}")
        if self.outcome_disc_radius < 0 or self.outcome_disc_max_step <= 0:
            raise ValueError(f"outcome_disc_radius must be >= 0 and outcome_disc_max_step > 0 [m], got "
                             f"{self.outcome_disc_radius}, {self.outcome_disc_max_step}")
        if self.outcome_disc_radius > 0 and not self.local_transition_loss:
            raise ValueError("outcome_disc_radius > 0 needs local_transition_loss=true (the disc is computed on the "
                             "executed cells' crops)")
        if self.retry_area_radius < 0 or self.retry_area_failures < 1:
            raise ValueError(f"retry_area_radius must be >= 0 [m] and retry_area_failures >= 1, got "
                             f"{self.retry_area_radius}, {self.retry_area_failures}")
        if self.retry_exclusion_radius < 0 or self.retry_min_height_change <= 0:
            raise ValueError(f"retry_exclusion_radius must be >= 0 and retry_min_height_change > 0 [m], got "
                             f"{self.retry_exclusion_radius}, {self.retry_min_height_change}")
        if self.greedy_rotations not in (1, 2, 4):
            raise ValueError(f"greedy_rotations must be 1, 2 or 4 quarter-turn views, got {self.greedy_rotations}")
        if not (math.isfinite(self.pick_centring_radius) and self.pick_centring_radius >= 0) or not (
                math.isfinite(self.pick_centring_max_step) and self.pick_centring_max_step > 0):
            raise ValueError(f"pick_centring_radius must be >= 0 and pick_centring_max_step > 0 [m], got "
                             f"{self.pick_centring_radius}, {self.pick_centring_max_step}")
        if self.pick_centring_tilt not in PICK_CENTRING_TILTS:
            raise ValueError(f"pick_centring_tilt must be one of {PICK_CENTRING_TILTS}, got {self.pick_centring_tilt!r}")
        if self.pick_erosion < 0:
            raise ValueError(f"pick_erosion must be >= 0 cells, got {self.pick_erosion}")
        if not self.trunk_channels or min(self.trunk_channels) < 1 or self.trunk_blocks < 0 or self.head_hidden < 1:
            raise ValueError(
                f"trunk_channels must be positive ints, trunk_blocks >= 0 and head_hidden >= 1; got "
                f"{self.trunk_channels}, {self.trunk_blocks}, {self.head_hidden}"
            )
        _ = self.grid  # raises ValueError for a non-square or empty grid
        if not self.input_features:
            self.input_features = self.default_input_features()
        if not self.output_features:
            self.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}

    @property
    def grid(self) -> WorkspaceGrid:
        """The metric workspace grid the maps live on."""
        return WorkspaceGrid(self.x_min, self.x_max, self.y_min, self.y_max, self.floor_z, self.map_height, self.map_width)

    def default_input_features(self) -> dict[str, PolicyFeature]:
        H, W = self.map_height, self.map_width
        return {
            OBS_COLOR: PolicyFeature(type=FeatureType.VISUAL, shape=(3, H, W)),
            OBS_HEIGHT: PolicyFeature(type=FeatureType.STATE, shape=(1, H, W)),
            OBS_MASK: PolicyFeature(type=FeatureType.STATE, shape=(1, H, W)),
        }

    def exploration_name(self, explore: bool = True) -> str:
        """How an actor with this config chooses grasps: `greedy`, `sac` or `ucb/<uncertainty>/<schedule>`
        (the task string of recorded grasp episodes and the label of online runs)."""
        if not explore:
            return "greedy"
        if self.exploration == "ucb":
            return f"ucb/{self.uncertainty}/{self.ucb_schedule}"
        return self.exploration

    @property
    def critic_outputs(self) -> int:
        return 2 if self.critic == "mv" else self.num_quantiles

    def set_dataset_feature_metadata(self, dataset_features: dict[str, dict]) -> None:
        """Called by LeRobot's `make_policy` with a dataset's features: keep only the three map
        keys (raw camera frames and targets are not policy inputs) and adopt the dataset's map size."""
        missing = [k for k in MAP_KEYS if k not in dataset_features]
        if missing:
            raise ValueError(
                f"The dataset lacks the top-down map feature(s) {missing} the uncgrasp policy needs "
                f"(it has {sorted(dataset_features)}); build them with lerobot_uncgrasp.perception.project_to_grid."
            )
        shapes = {k: _chw_shape(k, dataset_features[k]) for k in MAP_KEYS}
        sizes = {s[1:] for s in shapes.values()}
        if len(sizes) != 1:
            raise ValueError(f"The dataset's map features disagree on the map size: {shapes}")
        (H, W), = sizes
        if (H, W) != (self.map_height, self.map_width):
            logger.warning(
                "uncgrasp: the dataset's maps are %dx%d, the config said %dx%d; using the dataset's size.",
                H, W, self.map_height, self.map_width,
            )
            self.map_height, self.map_width = H, W
            _ = self.grid  # the workspace must still have square cells
        self.input_features = self.default_input_features()
        self.validate_features()

    def validate_features(self) -> None:
        """Keep only the three map inputs and check their shapes and the action's."""
        features = dict(self.input_features or {})
        missing = [k for k in MAP_KEYS if k not in features]
        if missing:
            raise ValueError(f"uncgrasp needs the input features {list(MAP_KEYS)}; missing {missing} (have {sorted(features)})")
        for key in MAP_KEYS:
            shape = tuple(features[key].shape)
            expected = (MAP_CHANNELS[key], self.map_height, self.map_width)
            if shape != expected:
                raise ValueError(
                    f"input feature {key} has shape {shape}, expected {expected} (map_height={self.map_height}, "
                    f"map_width={self.map_width}); set --policy.map_height/--policy.map_width to the maps' size"
                )
        self.input_features = {k: features[k] for k in MAP_KEYS}
        action = (self.output_features or {}).get(ACTION)
        if action is None or tuple(action.shape) != (ACTION_DIM,):
            raise ValueError(
                f"uncgrasp's output feature {ACTION!r} must have shape ({ACTION_DIM},) = (x, y, z, alpha, beta), "
                f"got {None if action is None else tuple(action.shape)}"
            )
        self.output_features = {ACTION: action}

    def get_optimizer_preset(self) -> AdamConfig:
        # The per-group learning rates (actor_lr, critic_lr, temperature_lr) come from
        # UncGraspPolicy.get_optim_params(); this lr is only the default for ungrouped params.
        return AdamConfig(
            lr=self.critic_lr, betas=self.adam_betas, eps=self.adam_eps,
            weight_decay=self.weight_decay, grad_clip_norm=self.grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineAnnealingWithWarmupSchedulerConfig | None:
        if self.lr_schedule == "cosine":
            return CosineAnnealingWithWarmupSchedulerConfig(num_warmup_steps=0)
        return None

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


def _chw_shape(key: str, feature: dict) -> tuple[int, int, int]:
    """A dataset feature's shape as (C, H, W): images stored (h, w, c) are transposed, (H, W)
    maps get a channel axis."""
    shape = tuple(feature["shape"])
    names = feature.get("names") or []
    if feature.get("dtype") in ("image", "video") and len(shape) == 3 and len(names) == 3 and names[2] in ("channel", "channels"):
        shape = (shape[2], shape[0], shape[1])
    elif len(shape) == 2:
        shape = (1, *shape)
    if len(shape) != 3 or shape[0] != MAP_CHANNELS[key]:
        raise ValueError(f"dataset feature {key} has shape {tuple(feature['shape'])}; expected ({MAP_CHANNELS[key]}, H, W)")
    return shape
