"""Training-step cost of the uncgrasp policy, each new path against the old one in the same run.

    .venv/bin/python benchmarks/bench_train.py                          # 96x128 maps, N = 3, batch 12, 1 thread
    .venv/bin/python benchmarks/bench_train.py --dataset_root=DS        # adds the data path of lerobot-train
    .venv/bin/python benchmarks/bench_train.py --output=docs/results/speed/bench_train.json

Cases (one step = forward, backward, gradient clipping, Adam, as lerobot-train and the learners do):
  dense/old                    the old dense offline step: the former trunk (OLD_TRUNK, receptive
                               field 54 cells) on the whole map, with augmentation, N agents;
  dense/full vs dense/crop     the same with today's trunk on the whole map or on `--crop` windows
                               (the default `--policy.dense_crop`);
  transition/<map>/old         a learner step on grasp transitions (one agent, as the online learners
                               run) as it was: the former trunk on the full map;
  .../old_trunk_local          the former trunk with the local path (crops of its receptive field);
  .../full|local               today's trunk, full-map path (`local_transition_loss=False`) or local,
                               at the half map and the full map: their ratio is what the map size costs;
  .../nchw                     the same with the channels-first encoder (the old memory layout);
  dense/crop/ensemble          dense/crop in the layout an N-member trunk uses (channels-first; the cases
                               above force the channels-last encoder on every trunk);
  dense/crop/agent[/blocks1]   one agent's dense step on the crops, N of them against dense/crop/ensemble
                               (dense/crop/blocks1: the same with a 1-block trunk);
  dense/crop<S>/blocks1        with --compare_crops S ...: dense/crop/blocks1 on S x S crops instead;
  dense/qr<K>[/old]            with --compare_quantiles K ...: the QR critic with K quantiles on 48x48 crops, 1-block
                               trunk; /old with the loss and actor pass before session 13 (`eager_quantile_huber`:
                               every term a new tensor, and the actor's Q as the mean of all K outputs);
  .../local/ensemble           the N agents' learner steps as one vectorised step (at the full map), against
                               N one-agent steps; .../blocks1 the same with a 1-block trunk;
  <case>/bf16                  with --bf16: the 1-block cases (the shipped trunk) under bf16 autocast, as
                               `--accelerator.mixed_precision=bf16` (lerobot-train) and `--mixed_precision=bf16`
                               (uncgrasp-online) run them: against float32, and vectorised against sequential.
With --dataset_root, the data path of lerobot-train per batch: decoding `batch_size` dataset items
(`LeRobotDataset.__getitem__`: maps, targets and the camera frames it stores), collating, and the
policy's preprocessor, in this process (as with --num_workers=0); and the learners' data path
(`Learner._transition_batch` and the preprocessor on a replay batch).

Timing: CPU seconds of this process (all threads), the median over `--repeats` rounds in which the
cases are interleaved, so that other jobs on a shared machine hit every case alike; wall seconds
are given too. Ratios are of medians measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import time

import numpy as np
import torch

from lerobot_uncgrasp.constants import (
    ACTION,
    GRASP_PIXEL,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    REWARD,
    TARGET_ACTION,
    TARGET_Q,
)

# The trunk and dense path before issue 12's trunk decision: the baseline of every "old" case.
OLD_TRUNK = dict(trunk_channels=[16, 32, 48, 64], trunk_blocks=2, dense_crop=None)



def dense_batch(batch_size: int, H: int, W: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    mask = (torch.rand(batch_size, 1, H, W, generator=g) > 0.05).float()
    return {
        OBS_COLOR: torch.rand(batch_size, 3, H, W, generator=g),
        OBS_HEIGHT: torch.rand(batch_size, 1, H, W, generator=g) * 0.08 * mask,
        OBS_MASK: mask,
        TARGET_Q: torch.rand(batch_size, H, W, generator=g),
        TARGET_ACTION: (torch.rand(batch_size, 2, H, W, generator=g) - 0.5) * 0.6,
    }


def transition_batch(batch_size: int, H: int, W: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    batch = {k: v for k, v in dense_batch(batch_size, H, W, seed).items() if k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)}
    batch[ACTION] = torch.cat([torch.rand(batch_size, 3, generator=g), (torch.rand(batch_size, 2, generator=g) - 0.5) * 0.6], 1)
    batch[GRASP_PIXEL] = torch.stack([torch.randint(0, H, (batch_size,), generator=g),
                                      torch.randint(0, W, (batch_size,), generator=g)], dim=1)
    batch[REWARD] = torch.randint(0, 2, (batch_size, 1), generator=g).float()
    return batch


def eager_quantile_huber(out: torch.Tensor, target: torch.Tensor, taus: torch.Tensor, kappa: float) -> torch.Tensor:
    """The QR critic's loss before session 13, verbatim: the baseline of the dense/qr<K>/old cases."""
    u = target.unsqueeze(2) - out  # (B, N, K, ...)
    huber = torch.where(u.abs() <= kappa, 0.5 * u.square(), kappa * (u.abs() - 0.5 * kappa))
    taus = taus.reshape(1, 1, -1, *([1] * (out.ndim - 3)))
    return ((taus - (u.detach() < 0).float()).abs() * huber / kappa).mean(dim=2)


def use_old_quantile_path(policy) -> None:
    """Put the session-12 QR path back on `policy`: the eager loss, and the actor's Q from all K outputs."""
    model = policy.model
    policy._critic_pixel_loss = lambda out, target: eager_quantile_huber(out, target, policy.quantile_taus,
                                                                         policy.config.huber_kappa)
    model.critic_q = lambda features, action, detach_weights=False: model.critic(features, action, detach_weights).mean(dim=2)


def make_step(batch: dict, channels_last: bool = True, old_quantile_path: bool = False, bf16: bool = False, **config):
    """A closure running one training step on `batch` with a fresh policy of `config` (with `bf16`, its forward
    pass under bf16 autocast; weights, gradients and Adam stay float32)."""
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy

    H, W = batch[OBS_HEIGHT].shape[-2:]
    cfg = UncGraspConfig(map_height=H, map_width=W, device="cpu", **config)
    torch.manual_seed(0)
    policy = UncGraspPolicy(cfg).train()
    policy.model.actor_trunk.channels_last = policy.model.critic_trunk.channels_last = channels_last
    if old_quantile_path:
        use_old_quantile_path(policy)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.grad_clip_norm)
        optimizer.step()

    return step


def measure(cases: dict, repeats: int, warmup: int = 1) -> dict[str, dict[str, float]]:
    for fn in cases.values():
        for _ in range(warmup):
            fn()
    times = {name: {"cpu": [], "wall": []} for name in cases}
    for _ in range(repeats):
        for name, fn in cases.items():
            wall, cpu = time.perf_counter(), time.process_time()
            fn()
            times[name]["cpu"].append(time.process_time() - cpu)
            times[name]["wall"].append(time.perf_counter() - wall)
    return {name: {f"{clock}_s": statistics.median(v) for clock, v in t.items()} for name, t in times.items()}


def data_path_cases(root: str, batch_size: int, H: int, W: int) -> dict:
    """lerobot-train's data path (decode + collate + preprocessor) and the learners' (replay batch
    -> tensors -> preprocessor), each as a closure producing one batch."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from torch.utils.data import default_collate

    from lerobot_uncgrasp.online.learner import Learner
    from lerobot_uncgrasp.policy import UncGraspConfig, make_uncgrasp_pre_post_processors

    ds = LeRobotDataset("local/bench", root=root)
    cfg = UncGraspConfig(map_height=H, map_width=W, device="cpu")
    pre, _ = make_uncgrasp_pre_post_processors(cfg)
    rng = np.random.default_rng(0)

    def lerobot_train_batch():
        items = [ds[int(i)] for i in rng.integers(0, len(ds), batch_size)]
        return pre(default_collate(items))

    g = np.random.default_rng(1)
    replay = {
        OBS_COLOR: g.integers(0, 255, (batch_size, 3, H, W), dtype=np.uint8),
        OBS_HEIGHT: g.random((batch_size, 1, H, W), dtype=np.float32) * 0.05,
        OBS_MASK: np.ones((batch_size, 1, H, W), np.float32),
        ACTION: g.random((batch_size, 5), dtype=np.float32),
        GRASP_PIXEL: np.stack([g.integers(0, H, batch_size), g.integers(0, W, batch_size)], 1),
        REWARD: g.random((batch_size, 1), dtype=np.float32).round(),
    }

    def learner_batch():
        return pre(Learner._transition_batch(None, replay))

    features = sorted(k for k in ds.features if not k.startswith(("index", "task", "episode", "frame", "timestamp")))
    return {"data/lerobot_train": lerobot_train_batch, "data/learner": learner_batch}, features


def add_step_arguments(ap: argparse.ArgumentParser) -> None:
    """The arguments every training-step benchmark shares: map size, batch, ensemble, torch threads."""
    ap.add_argument("--height", type=int, default=96)
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--batch_size", type=int, default=12)
    ap.add_argument("--ensemble_size", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_step_arguments(ap)
    ap.add_argument("--crop", type=int, nargs=2, default=[64, 64], help="the dense crop compared with the whole map (the default dense_crop)")
    ap.add_argument("--compare_crops", type=int, nargs="*", default=[], metavar="S",
                    help="square dense crops S x S to time against --crop, with the 1-block trunk (dense/crop<S>/blocks1)")
    ap.add_argument("--compare_quantiles", type=int, nargs="*", default=[], metavar="K",
                    help="QR critics with K quantiles to time, each against its old loss and actor pass (dense/qr<K>[/old])")
    ap.add_argument("--bf16", action="store_true", help="also time the 1-block cases under bf16 autocast (<case>/bf16)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dataset_root", default=None, help="a dataset of uncgrasp-make-dataset at --height x --width")
    ap.add_argument("--skip", nargs="*", default=[], help="case-name prefixes to leave out (e.g. dense/ nchw)")
    ap.add_argument("--output", default=None, help="also write the results as JSON here")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    H, W, B, N = args.height, args.width, args.batch_size, args.ensemble_size
    h2, w2 = H // 2, W // 2

    dense = dense_batch(B, H, W)
    cases = {
        "dense/old": make_step(dense, ensemble_size=N, **OLD_TRUNK),
        "dense/full": make_step(dense, ensemble_size=N, dense_crop=None),
        "dense/crop": make_step(dense, ensemble_size=N, dense_crop=list(args.crop)),
        "dense/full/nchw": make_step(dense, channels_last=False, ensemble_size=N, dense_crop=None),
        # One agent's dense step on the same crops: N of them against the vectorised N-agent step.
        "dense/crop/ensemble": make_step(dense, channels_last=False, ensemble_size=N, dense_crop=list(args.crop)),
        "dense/crop/agent": make_step(dense, ensemble_size=1, bootstrap="none", dense_crop=list(args.crop)),
        "dense/crop/blocks1": make_step(dense, channels_last=False, ensemble_size=N, dense_crop=list(args.crop), trunk_blocks=1),
        "dense/crop/agent/blocks1": make_step(dense, ensemble_size=1, bootstrap="none", dense_crop=list(args.crop), trunk_blocks=1),
    }
    for size in args.compare_crops:
        cases[f"dense/crop{size}/blocks1"] = make_step(dense, channels_last=False, ensemble_size=N, dense_crop=[size, size],
                                                       trunk_blocks=1)
    for k in args.compare_quantiles:
        for old in (False, True):
            cases[f"dense/qr{k}" + "/old" * old] = make_step(dense, channels_last=False, old_quantile_path=old, ensemble_size=N,
                                                         dense_crop=[48, 48], trunk_blocks=1, critic="qr", num_quantiles=k)
    for (h, w) in ((h2, w2), (H, W)):
        t = transition_batch(B, h, w)
        learner = dict(ensemble_size=1, bootstrap="none")
        cases[f"transition/{h}x{w}/old"] = make_step(t, local_transition_loss=False, **OLD_TRUNK, **learner)
        cases[f"transition/{h}x{w}/old_trunk_local"] = make_step(t, **OLD_TRUNK, **learner)
        cases[f"transition/{h}x{w}/full"] = make_step(t, local_transition_loss=False, **learner)
        cases[f"transition/{h}x{w}/local"] = make_step(t, **learner)
        cases[f"transition/{h}x{w}/full/nchw"] = make_step(t, channels_last=False, local_transition_loss=False, **learner)
    # The N agents as one vectorised step on their (bootstrap-weighted) transitions, in the layout an N-member
    # trunk uses (channels-first), against N one-agent learner steps ("local" above).
    t = transition_batch(B, H, W)
    cases[f"transition/{H}x{W}/local/ensemble"] = make_step(t, channels_last=False, ensemble_size=N)
    for blocks in (1,):  # the trunk of pretrained/offline-mv-n3-96x128-mixed
        cases[f"transition/{H}x{W}/local/blocks{blocks}"] = make_step(t, trunk_blocks=blocks, **learner)
        cases[f"transition/{H}x{W}/local/ensemble/blocks{blocks}"] = make_step(t, channels_last=False, ensemble_size=N,
                                                                                trunk_blocks=blocks)
    if args.bf16:  # the four 1-block cases above, each with the same batch and config
        crop, agent = dict(dense_crop=list(args.crop), trunk_blocks=1), dict(trunk_blocks=1, **learner)
        twins = {
            "dense/crop/blocks1": (dense, dict(channels_last=False, ensemble_size=N, **crop)),
            "dense/crop/agent/blocks1": (dense, dict(ensemble_size=1, bootstrap="none", **crop)),
            f"transition/{H}x{W}/local/blocks1": (t, agent),
            f"transition/{H}x{W}/local/ensemble/blocks1": (t, dict(channels_last=False, ensemble_size=N, trunk_blocks=1)),
        }
        for name, (batch, config) in twins.items():
            cases[f"{name}/bf16"] = make_step(batch, bf16=True, **config)
        bf16_twins = list(twins)
    features = None
    if args.dataset_root:
        data_cases, features = data_path_cases(args.dataset_root, B, H, W)
        cases.update(data_cases)
    cases = {k: v for k, v in cases.items() if not any(k.startswith(s) or s in k.split("/") for s in args.skip)}

    result = {"map": [H, W], "batch_size": B, "ensemble_size": N, "crop": args.crop, "torch_threads": torch.get_num_threads(),
              "repeats": args.repeats, "dataset_features": features, "cases": measure(cases, args.repeats)}
    c = {k: v["cpu_s"] for k, v in result["cases"].items()}

    def ratio(a, b):
        return c[a] / c[b] if a in c and b in c else None

    result["ratios_cpu"] = {
        "dense crop / dense old (old trunk, whole map)": ratio("dense/crop", "dense/old"),
        "dense crop / dense full": ratio("dense/crop", "dense/full"),
        "dense full / dense old (the trunk alone)": ratio("dense/full", "dense/old"),
        "dense full channels-last / nchw": ratio("dense/full", "dense/full/nchw"),
        f"transition local / old at {H}x{W}": ratio(f"transition/{H}x{W}/local", f"transition/{H}x{W}/old"),
        f"transition local / full at {H}x{W}": ratio(f"transition/{H}x{W}/local", f"transition/{H}x{W}/full"),
        f"transition local / full at {h2}x{w2}": ratio(f"transition/{h2}x{w2}/local", f"transition/{h2}x{w2}/full"),
        f"transition {H}x{W} / {h2}x{w2}, new (local)": ratio(f"transition/{H}x{W}/local", f"transition/{h2}x{w2}/local"),
        f"transition {H}x{W} / {h2}x{w2}, old trunk, local":
            ratio(f"transition/{H}x{W}/old_trunk_local", f"transition/{h2}x{w2}/old_trunk_local"),
        f"transition {H}x{W} / {h2}x{w2}, old (old trunk, full map)": ratio(f"transition/{H}x{W}/old", f"transition/{h2}x{w2}/old"),
        f"transition full channels-last / nchw at {H}x{W}": ratio(f"transition/{H}x{W}/full", f"transition/{H}x{W}/full/nchw"),
        "lerobot-train data path / dense crop step": ratio("data/lerobot_train", "dense/crop"),
        "lerobot-train data path / dense old step": ratio("data/lerobot_train", "dense/old"),
        f"learner data path / transition local step at {H}x{W}": ratio("data/learner", f"transition/{H}x{W}/local"),
        f"dense crop, vectorised N = {N} / {N} sequential agents": ratio("dense/crop/ensemble", "dense/crop/agent") and
            ratio("dense/crop/ensemble", "dense/crop/agent") / N,
        f"dense crop, vectorised N = {N} / {N} sequential agents, 1-block trunk":
            ratio("dense/crop/blocks1", "dense/crop/agent/blocks1") and ratio("dense/crop/blocks1", "dense/crop/agent/blocks1") / N,
        f"transition local, vectorised N = {N} / {N} sequential agents at {H}x{W}":
            ratio(f"transition/{H}x{W}/local/ensemble", f"transition/{H}x{W}/local") and
            ratio(f"transition/{H}x{W}/local/ensemble", f"transition/{H}x{W}/local") / N,
        f"transition local, vectorised N = {N} / {N} sequential agents at {H}x{W}, 1-block trunk":
            ratio(f"transition/{H}x{W}/local/ensemble/blocks1", f"transition/{H}x{W}/local/blocks1") and
            ratio(f"transition/{H}x{W}/local/ensemble/blocks1", f"transition/{H}x{W}/local/blocks1") / N,
        f"transition local, 1-block / default trunk at {H}x{W}":
            ratio(f"transition/{H}x{W}/local/blocks1", f"transition/{H}x{W}/local"),
    }
    if args.bf16:
        for name in bf16_twins:
            result["ratios_cpu"][f"{name}: bf16 / float32"] = ratio(f"{name}/bf16", name)
        for kind, ens, agent in (("dense crop", "dense/crop/blocks1", "dense/crop/agent/blocks1"),
                                 (f"transition local at {H}x{W}", f"transition/{H}x{W}/local/ensemble/blocks1",
                                  f"transition/{H}x{W}/local/blocks1")):
            result["ratios_cpu"][f"{kind}, vectorised N = {N} / {N} sequential agents, 1-block trunk, both bf16"] = \
                ratio(f"{ens}/bf16", f"{agent}/bf16") / N
            result["ratios_cpu"][f"{kind}, vectorised N = {N} bf16 / {N} sequential agents float32, 1-block trunk"] = \
                ratio(f"{ens}/bf16", agent) / N
    for size in args.compare_crops:
        result["ratios_cpu"][f"dense crop {size}x{size} / {args.crop[0]}x{args.crop[1]}, 1-block trunk"] = \
            ratio(f"dense/crop{size}/blocks1", "dense/crop/blocks1")
    for k in args.compare_quantiles:
        result["ratios_cpu"][f"dense qr{k} / its old loss and actor pass"] = ratio(f"dense/qr{k}", f"dense/qr{k}/old")
        base = args.compare_quantiles[0]
        if k != base:
            result["ratios_cpu"][f"dense qr{k} / qr{base}"] = ratio(f"dense/qr{k}", f"dense/qr{base}")
            result["ratios_cpu"][f"dense qr{k} / qr{base}, old path"] = ratio(f"dense/qr{k}/old", f"dense/qr{base}/old")
    result["ratios_cpu"] = {k: v for k, v in result["ratios_cpu"].items() if v is not None}
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for name, t in result["cases"].items():
        print(f"{name:36s} cpu {t['cpu_s']:7.3f} s   wall {t['wall_s']:7.3f} s")
    for name, r in result["ratios_cpu"].items():
        print(f"{name:60s} {r:6.2f}")
    if args.output:
        with open(args.output, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
