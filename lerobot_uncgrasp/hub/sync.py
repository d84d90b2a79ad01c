"""Background Hub sync of an online run: episodes and checkpoints every M minutes, retried with backoff.

The robot loop never waits on the Hub: pushes run in a daemon thread, a failed push (Hub
unreachable, upload cut mid-way) is retried with exponential backoff, and local data is only ever
read (each push uploads a fresh staged copy), so nothing local is lost whatever the Hub does.
A push is skipped when nothing changed since the last successful one.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_uncgrasp.hub.transfer import HubLayoutError, find_pretrained_model, push_checkpoint, push_dataset

logger = logging.getLogger(__name__)


@dataclass
class SyncJob:
    """One thing to keep in sync: a dataset root or a checkpoint (a run folder: its latest checkpoint)."""

    kind: str  # "dataset" or "checkpoint"
    local: Path
    repo_id: str
    private: bool = False
    lock: threading.Lock | None = None  # held by the writer while a bin is being folded in (datasets)
    metrics: Callable[[], dict] | None = None  # for checkpoints: metrics to put on the card
    # State, updated by the sync thread.
    last_fingerprint: str | None = None
    last_push_s: float | None = None
    last_error: str | None = None
    failures: int = 0
    pushes: int = 0
    next_due_s: float = 0.0

    def __post_init__(self):
        if self.kind not in ("dataset", "checkpoint"):
            raise ValueError(f"SyncJob kind must be 'dataset' or 'checkpoint', got {self.kind!r}")
        self.local = Path(self.local)


def folder_fingerprint(folder: Path) -> str:
    """Changes when any file under `folder` is added, removed, resized or rewritten."""
    h = hashlib.sha1()
    for f in sorted(p for p in Path(folder).rglob("*") if p.is_file()):
        st = f.stat()
        h.update(f"{f.relative_to(folder)}|{st.st_size}|{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


@dataclass
class HubSync:
    """Push `jobs` every `every_s` seconds in a background thread; after a failure retry after
    `retry_base_s`, doubling up to `every_s`. `api` is an `HfApi` (None: a default one)."""

    jobs: list[SyncJob]
    every_s: float = 600.0
    retry_base_s: float = 10.0
    api: object | None = None
    staging_root: Path | None = None
    _stop: threading.Event = field(default_factory=threading.Event, init=False, repr=False)
    _wake: threading.Event = field(default_factory=threading.Event, init=False, repr=False)
    _thread: threading.Thread | None = field(default=None, init=False, repr=False)
    _busy: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    def __post_init__(self):
        if self.every_s <= 0 or self.retry_base_s <= 0:
            raise ValueError("every_s and retry_base_s must be positive")
        if self.staging_root is None:
            self.staging_root = Path(tempfile.mkdtemp(prefix="uncgrasp-hub-"))
        if self.api is None:
            from huggingface_hub import HfApi

            self.api = HfApi()

    # -------------------------------------------------------------- one pass
    def _source(self, job: SyncJob) -> Path:
        return job.local if job.kind == "dataset" else find_pretrained_model(job.local)

    def push_job(self, job: SyncJob) -> bool:
        """Push one job now if its content changed; True on success or nothing to do. Never raises."""
        try:
            source = self._source(job)
            with job.lock if job.lock is not None else contextlib.nullcontext():  # not while a bin is folded in
                fingerprint = folder_fingerprint(source)
            if fingerprint == job.last_fingerprint:
                return True
            staging = self.staging_root / hashlib.sha1(f"{job.kind}:{job.repo_id}".encode()).hexdigest()[:12]
            if job.kind == "dataset":
                push_dataset(source, job.repo_id, staging, api=self.api, private=job.private, lock=job.lock)
            else:
                metrics = job.metrics() if job.metrics is not None else None
                push_checkpoint(source, job.repo_id, staging, metrics=metrics, api=self.api, private=job.private)
        except HubLayoutError as e:  # nothing to push yet (no checkpoint, no finished bin): not a Hub failure
            logger.debug("Hub sync %s: %s", job.repo_id, e)
            return True
        except Exception as e:  # the Hub, the network, anything: keep the robot running, retry later
            job.failures += 1
            job.last_error = f"{type(e).__name__}: {e}"
            logger.warning("Hub sync of %s %s failed (%d in a row), will retry: %s", job.kind, job.repo_id, job.failures, job.last_error)
            return False
        job.last_fingerprint = fingerprint
        job.last_push_s = time.time()
        job.last_error = None
        job.failures = 0
        job.pushes += 1
        logger.info("Hub sync: pushed %s %s", job.kind, job.repo_id)
        return True

    def sync_now(self) -> bool:
        """Push every job once (in the caller's thread); True when all succeeded."""
        with self._busy:
            return all([self.push_job(job) for job in self.jobs])

    def retry_delay(self, failures: int) -> float:
        return min(self.every_s, self.retry_base_s * 2 ** max(0, failures - 1))

    # -------------------------------------------------------------- background thread
    def _run(self) -> None:
        now = time.monotonic()
        for job in self.jobs:
            job.next_due_s = now + self.every_s
        while not self._stop.is_set():
            now = time.monotonic()
            for job in self.jobs:
                if self._stop.is_set():
                    break
                if now >= job.next_due_s:
                    with self._busy:
                        ok = self.push_job(job)
                    job.next_due_s = time.monotonic() + (self.every_s if ok else self.retry_delay(job.failures))
            wait = max(0.0, min(job.next_due_s for job in self.jobs) - time.monotonic()) if self.jobs else self.every_s
            self._wake.wait(wait)
            self._wake.clear()

    def start(self) -> HubSync:
        if self._thread is not None and self._thread.is_alive():
            return self
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="uncgrasp-hub-sync", daemon=True)
        self._thread.start()
        return self

    def stop(self, final_push: bool = True, timeout_s: float = 60.0) -> bool:
        """Stop the thread; with `final_push`, push what changed once more (bounded by `timeout_s`).
        Returns True when everything local is on the Hub."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        if not final_push:
            return False
        done = threading.Event()
        result = {}

        def final():
            result["ok"] = self.sync_now()
            done.set()

        threading.Thread(target=final, name="uncgrasp-hub-final-push", daemon=True).start()
        if not done.wait(timeout_s):
            logger.warning("Final Hub push did not finish within %.0f s; local data is kept and can be pushed with uncgrasp-hub", timeout_s)
            return False
        return result["ok"]

    def status(self) -> list[dict]:
        return [
            {"kind": j.kind, "repo_id": j.repo_id, "pushes": j.pushes, "failures": j.failures, "last_error": j.last_error}
            for j in self.jobs
        ]
