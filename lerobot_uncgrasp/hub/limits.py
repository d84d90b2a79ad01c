"""Time limits for every Hub call: connect and read timeouts, a total deadline, retries with backoff.

huggingface_hub's shared httpx client has no timeout, and many of its calls pass `timeout=None`
explicitly, so against an endpoint that accepts a connection and never answers a push or a pull
waits forever. Two bounds close that:

- `install_http_timeouts()` puts a transport under huggingface_hub's client that fills in the
  connect / read / write / pool timeouts of every request that has none (explicit values stay);
- `bounded_hub_call()` runs one Hub operation (a push, a pull) in a worker thread under a total
  deadline, retries transient failures (timeouts, refused or reset connections, 5xx, 429) with
  exponential backoff, and raises `HubUnavailable` with a one-line message naming the endpoint.
  On a deadline the worker thread is left behind (a daemon; its socket times out on its own):
  the caller, the robot loop, goes on.

Limits come from the environment (UNCGRASP_HUB_CONNECT_S, UNCGRASP_HUB_READ_S,
UNCGRASP_HUB_DEADLINE_S, UNCGRASP_HUB_RETRIES, UNCGRASP_HUB_BACKOFF_S) or `set_hub_limits()`.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class HubLimits:
    connect_s: float = 10.0  # TCP + TLS connect
    read_s: float = 60.0  # longest wait for the next bytes of an answer
    deadline_s: float = 1800.0  # one whole operation (a push of a dataset), retries included
    retries: int = 3  # further tries after a transient failure
    backoff_s: float = 2.0  # wait before the first retry, doubled each time

    def __post_init__(self):
        for name in ("connect_s", "read_s", "deadline_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"HubLimits.{name} must be positive, got {getattr(self, name)}")
        if self.retries < 0 or self.backoff_s < 0:
            raise ValueError(f"HubLimits.retries and backoff_s must be >= 0, got {self.retries}, {self.backoff_s}")

    @classmethod
    def from_env(cls) -> HubLimits:
        d = cls()
        env = {"connect_s": "UNCGRASP_HUB_CONNECT_S", "read_s": "UNCGRASP_HUB_READ_S", "deadline_s": "UNCGRASP_HUB_DEADLINE_S",
               "retries": "UNCGRASP_HUB_RETRIES", "backoff_s": "UNCGRASP_HUB_BACKOFF_S"}
        values = {}
        for field_name, var in env.items():
            raw = os.environ.get(var)
            if raw:
                try:
                    values[field_name] = type(getattr(d, field_name))(float(raw))
                except ValueError as e:
                    raise ValueError(f"{var}={raw!r} is not a number") from e
        return replace(d, **values)


class HubUnavailable(ConnectionError):
    """A Hub operation could not finish: unreachable, not answering, or out of time. Local data is untouched."""


_limits = HubLimits.from_env()
_installed = False
_install_lock = threading.Lock()


def hub_limits() -> HubLimits:
    return _limits


def set_hub_limits(limits: HubLimits) -> HubLimits:
    """Use `limits` from now on (for every thread); returns the previous ones."""
    global _limits
    previous, _limits = _limits, limits
    install_http_timeouts()
    return previous


def install_http_timeouts() -> None:
    """Give every request of huggingface_hub's shared client the current connect/read timeouts
    unless it sets its own (idempotent)."""
    global _installed
    with _install_lock:
        if _installed:
            return
        from huggingface_hub.utils import _http as hf_http

        httpx = _httpx()

        class BoundedTransport(httpx.HTTPTransport):
            def handle_request(self, request: httpx.Request) -> httpx.Response:
                limits = _limits
                t = dict(request.extensions.get("timeout") or {})
                for key, value in (("connect", limits.connect_s), ("read", limits.read_s),
                                   ("write", limits.read_s), ("pool", limits.connect_s)):
                    if t.get(key) is None:
                        t[key] = value
                request.extensions["timeout"] = t
                return super().handle_request(request)

        def factory() -> httpx.Client:
            return httpx.Client(event_hooks={"request": [hf_http.hf_request_event_hook]}, follow_redirects=True,
                                transport=BoundedTransport(), timeout=None)

        hf_http.set_client_factory(factory)
        _installed = True


def _httpx():
    """The HTTP client module huggingface_hub uses: `httpx` (1.x) or its fork `httpx2` (2.x)."""
    from huggingface_hub.utils import _http as hf_http

    module = getattr(hf_http, "httpx2", None) or getattr(hf_http, "httpx", None)
    if module is None:
        raise ImportError("huggingface_hub's HTTP client (httpx or httpx2) was not found")
    return module


def endpoint_of(api) -> str:
    endpoint = getattr(api, "endpoint", None)
    if not endpoint:
        from huggingface_hub import constants

        endpoint = constants.ENDPOINT
    return str(endpoint)


def _chain(e: BaseException):
    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        yield e
        e = e.__cause__ or e.__context__


def is_transient(e: BaseException) -> bool:
    """A failure that a later try may not see: a timeout, a refused/reset/broken connection, 5xx or 429."""
    from huggingface_hub.errors import HfHubHTTPError, OfflineModeIsEnabled

    httpx = _httpx()

    for err in _chain(e):
        if isinstance(err, OfflineModeIsEnabled):
            return False
        if isinstance(err, HfHubHTTPError):
            status = getattr(getattr(err, "response", None), "status_code", None)
            return status is None or status == 429 or status >= 500
        if isinstance(err, httpx.TimeoutException | httpx.NetworkError | httpx.RemoteProtocolError | TimeoutError | ConnectionError):
            return True
    return False


def _short(e: BaseException) -> str:
    """The innermost useful line of an error chain (not a 75-line traceback)."""
    errors = list(_chain(e))
    inner = errors[-1]
    text = str(inner).strip().splitlines()[0] if str(inner).strip() else ""
    return f"{type(inner).__name__}: {text}" if text else type(inner).__name__


def bounded_hub_call[T](fn: Callable[[], T], what: str, endpoint: str, limits: HubLimits | None = None) -> T:
    """`fn()` (one Hub operation) under `limits`: each try in a worker thread, the whole thing within
    `deadline_s`, transient failures retried after backoff_s, 2*backoff_s, ... Raises
    `HubUnavailable` naming `endpoint` when it cannot finish; other errors (auth, not found, bad
    input) are raised at once with the endpoint added to the message."""
    limits = limits or _limits
    install_http_timeouts()
    from huggingface_hub.errors import OfflineModeIsEnabled

    start = time.monotonic()
    deadline = start + limits.deadline_s
    last: BaseException | None = None
    for attempt in range(limits.retries + 1):
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        box: dict = {}
        done = threading.Event()

        def run(box=box, done=done):
            try:
                box["value"] = fn()
            except BaseException as e:  # handed to the caller's thread
                box["error"] = e
            finally:
                done.set()

        threading.Thread(target=run, name=f"uncgrasp-hub: {what}", daemon=True).start()
        if not done.wait(remaining):
            raise HubUnavailable(
                f"{what}: the Hub at {endpoint} did not finish within the {limits.deadline_s:.0f} s deadline "
                f"(try {attempt + 1}; connect timeout {limits.connect_s:.0f} s, read timeout {limits.read_s:.0f} s); "
                f"local data is untouched. Check the endpoint (HF_ENDPOINT, --endpoint) or raise UNCGRASP_HUB_DEADLINE_S"
            )
        if "error" not in box:
            return box["value"]
        last = box["error"]
        if any(isinstance(err, OfflineModeIsEnabled) for err in _chain(last)):
            raise HubUnavailable(f"{what}: offline mode is on (HF_HUB_OFFLINE=1), the Hub at {endpoint} is not contacted") from last
        if not is_transient(last):
            if _reraisable(last):
                raise type(last)(f"{what} at {endpoint}: {_short(last)}") from last
            raise last
        wait = min(limits.backoff_s * 2**attempt, max(0.0, deadline - time.monotonic()))
        if attempt < limits.retries:
            logger.warning("%s: the Hub at %s failed (%s); retry %d/%d in %.1f s", what, endpoint, _short(last), attempt + 1,
                           limits.retries, wait)
            time.sleep(wait)
    raise HubUnavailable(
        f"{what}: the Hub at {endpoint} could not be reached after {attempt + 1} tries in "
        f"{time.monotonic() - start:.0f} s ({_short(last) if last else 'out of time'}); local data is untouched"
    ) from last


def _reraisable(e: BaseException) -> bool:
    """Whether type(e)(message) builds an exception of the same type (simple constructors only)."""
    try:
        return type(type(e)("x")) is type(e)
    except Exception:
        return False
