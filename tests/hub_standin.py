"""A STAND-IN for the Hugging Face Hub HTTP API: a small HTTP server on 127.0.0.1 (a free port) that
`HfApi(endpoint=...)`, `hf_hub_download`, `snapshot_download`, LeRobot's `LeRobotDataset` and
`lerobot-eval --policy.path=<repo id>` (with HF_ENDPOINT) talk to. Nothing here reaches the real Hub.

Upload side: repos/create, validate-yaml, preupload, commit (ndjson, inline base64 files), tag.
Download side: repo info (`/api/{models,datasets}/<repo>/revision/<rev>`), the file tree
(`.../tree/<rev>`), refs (`.../refs`, where LeRobot looks for the dataset's version tag) and files
(HEAD and GET `/<repo>/resolve/<rev>/<path>`, `/datasets/<repo>/resolve/...`), with the headers
huggingface_hub reads (X-Repo-Commit, ETag = the git blob id, Content-Length) and its error codes
(X-Error-Code: RepoNotFound, RevisionNotFound, EntryNotFound). A repo holds one revision, its last
commit; `main`, any tag and that commit's id name it.

`SilentServer` accepts connections and never answers: a Hub that hangs.

`drop_commits` cuts the next N commit uploads off mid-body (the connection closes without an
answer, as a dying network would); `hold_commits` makes commits wait until it is set.
"""

from __future__ import annotations

import base64
import hashlib
import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import unquote, urlsplit

import yaml

NO_COMMIT = "0" * 40  # the revision of a repo created and never committed to


def git_blob_id(data: bytes) -> str:
    """The id git (and the Hub's ETag) gives a file that is not stored in LFS."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


class StandInHub(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self):
        super().__init__(("127.0.0.1", 0), _Handler)
        self.repos: dict[tuple[str, str], dict[str, bytes]] = {}
        self.tags: dict[tuple[str, str], list[str]] = {}
        self.heads: dict[tuple[str, str], str] = {}  # (type, repo id) -> id of its last commit
        self.commits = 0
        self.drop_commits = 0
        self.hold_commits: threading.Event | None = None
        self.commit_started = threading.Event()
        self.requests: list[str] = []
        self.cards: list[str] = []

    @property
    def endpoint(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}"

    def start(self) -> StandInHub:
        threading.Thread(target=self.serve_forever, name="stand-in Hub", daemon=True).start()
        return self

    def stop(self) -> None:
        if self.hold_commits is not None:
            self.hold_commits.set()
        self.shutdown()
        self.server_close()

    def revision_of(self, key: tuple[str, str], revision: str) -> str | None:
        """The commit id `revision` names in repo `key`, None when it names none."""
        head = self.heads.get(key, NO_COMMIT)
        return head if revision in ("main", head, *self.tags.get(key, [])) else None


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *args):
        pass

    def _reply(self, status: int, payload, headers: dict[str, str] | None = None) -> None:
        body = json.dumps(payload).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _error(self, code: str, message: str) -> None:
        self._reply(404, {"error": message}, {"X-Error-Code": code})

    # ------------------------------------------------------------------ downloads
    def do_HEAD(self):
        self._download()

    def do_GET(self):
        self._download()

    def _download(self):
        hub: StandInHub = self.server
        path = unquote(urlsplit(self.path).path)
        hub.requests.append(f"{self.command} {path}")
        parts = path.strip("/").split("/")
        if parts[0] == "api" and len(parts) >= 4 and parts[1] in ("models", "datasets"):
            return self._api_get(hub, parts[1][:-1], f"{parts[2]}/{parts[3]}", parts[4:])
        if parts[0] == "datasets":
            repo_type, parts = "dataset", parts[1:]
        else:
            repo_type = "model"
        if len(parts) >= 5 and parts[2] == "resolve":
            return self._file(hub, repo_type, f"{parts[0]}/{parts[1]}", parts[3], "/".join(parts[4:]))
        self._reply(404, {"error": f"stand-in Hub does not serve {self.command} {path}"})

    def _repo(self, hub: StandInHub, repo_type: str, repo_id: str, revision: str):
        key = (repo_type, repo_id)
        if key not in hub.repos:
            self._error("RepoNotFound", f"Repository Not Found: {repo_type} {repo_id}")
            return None, None
        sha = hub.revision_of(key, revision)
        if sha is None:
            self._error("RevisionNotFound", f"Invalid rev id: {revision}")
            return None, None
        return hub.repos[key], sha

    def _api_get(self, hub: StandInHub, repo_type: str, repo_id: str, rest: list[str]):
        if rest == ["refs"]:
            if (repo_type, repo_id) not in hub.repos:
                return self._error("RepoNotFound", f"Repository Not Found: {repo_type} {repo_id}")
            sha = hub.heads.get((repo_type, repo_id), NO_COMMIT)
            tags = [{"name": t, "ref": f"refs/tags/{t}", "targetCommit": sha} for t in hub.tags.get((repo_type, repo_id), [])]
            return self._reply(200, {"branches": [{"name": "main", "ref": "refs/heads/main", "targetCommit": sha}],
                                     "tags": tags, "converts": []})
        if len(rest) >= 2 and rest[0] in ("revision", "tree"):
            files, sha = self._repo(hub, repo_type, repo_id, rest[1])
            if files is None:
                return None
            if rest[0] == "revision":
                return self._reply(200, {"id": repo_id, "sha": sha, "private": False, "disabled": False,
                                         "siblings": [{"rfilename": p} for p in sorted(files)]})
            prefix = "/".join(rest[2:])
            entries = [{"type": "file", "path": p, "size": len(data), "oid": git_blob_id(data)}
                       for p, data in sorted(files.items()) if not prefix or p.startswith(prefix.rstrip("/") + "/")]
            return self._reply(200, entries)
        self._reply(404, {"error": f"stand-in Hub does not serve {self.path}"})

    def _file(self, hub: StandInHub, repo_type: str, repo_id: str, revision: str, file_path: str):
        files, sha = self._repo(hub, repo_type, repo_id, revision)
        if files is None:
            return
        if file_path not in files:
            return self._error("EntryNotFound", f"{file_path} does not exist in {repo_id} at {revision}")
        data = files[file_path]
        self.send_response(200)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(len(data)))
        self.send_header("X-Repo-Commit", sha)
        self.send_header("ETag", f'"{git_blob_id(data)}"')
        self.end_headers()
        if self.command == "GET":
            self.wfile.write(data)

    # ------------------------------------------------------------------ uploads
    def do_POST(self):
        hub: StandInHub = self.server
        path = self.path.split("?")[0]
        hub.requests.append(f"POST {path}")
        length = int(self.headers.get("Content-Length", 0))
        parts = path.strip("/").split("/")
        if path == "/api/repos/create":
            req = json.loads(self.rfile.read(length))
            repo_type = req.get("type", "model")
            repo_id = f"{req['organization']}/{req['name']}" if req.get("organization") else req["name"]
            hub.repos.setdefault((repo_type, repo_id), {})
            return self._reply(200, {"url": f"{hub.endpoint}/{repo_id}", "name": repo_id})
        if path == "/api/validate-yaml":  # the Hub checks a card's front matter before a commit
            content = json.loads(self.rfile.read(length))["content"]
            try:
                meta = yaml.safe_load(content.split("---")[1]) if content.startswith("---") else {}
                errors = [] if isinstance(meta, dict) else [{"message": "front matter is not a mapping"}]
            except yaml.YAMLError as e:
                errors = [{"message": str(e)}]
            hub.cards.append(content)
            return self._reply(400 if errors else 200, {"errors": errors, "warnings": []})
        if len(parts) >= 6 and parts[0] == "api":
            repo_type, repo_id, action = parts[1][:-1], f"{parts[2]}/{parts[3]}", parts[4]
            if action == "preupload":
                req = json.loads(self.rfile.read(length))
                files = [{"path": f["path"], "uploadMode": "regular", "shouldIgnore": False} for f in req["files"]]
                return self._reply(200, {"files": files})
            if action == "commit":
                hub.commit_started.set()
                if hub.hold_commits is not None:
                    hub.hold_commits.wait(30)
                if hub.drop_commits > 0:
                    hub.drop_commits -= 1
                    self.rfile.read(max(1, length // 2))  # half the upload arrives, then the link dies
                    self.close_connection = True
                    self.connection.shutdown(2)
                    return
                lines = [json.loads(line) for line in self.rfile.read(length).splitlines() if line.strip()]
                files = hub.repos.setdefault((repo_type, repo_id), {})
                for item in lines:
                    if item["key"] == "file":
                        files[item["value"]["path"]] = base64.b64decode(item["value"]["content"])
                hub.commits += 1
                oid = f"{hub.commits:040x}"
                hub.heads[(repo_type, repo_id)] = oid
                return self._reply(200, {"commitUrl": f"{hub.endpoint}/{repo_id}/commit/{oid}", "commitOid": oid})
            if action == "tag":
                req = json.loads(self.rfile.read(length))
                hub.tags.setdefault((repo_type, repo_id), []).append(req["tag"])
                return self._reply(200, {})
        self.rfile.read(length)
        self._reply(404, {"error": f"stand-in Hub does not serve {path}"})


class SilentServer:
    """Accepts TCP connections on 127.0.0.1 and never sends a byte: a Hub that hangs."""

    def __init__(self):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(64)
        self.held = []
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._accept, daemon=True)
        self.thread.start()

    def _accept(self):
        self.sock.settimeout(0.1)
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
                self.held.append(conn)  # held open, never answered
            except OSError:
                continue

    @property
    def endpoint(self) -> str:
        return f"http://127.0.0.1:{self.sock.getsockname()[1]}"

    def close(self):
        self._stop.set()
        self.thread.join(2)
        for c in self.held:
            c.close()
        self.sock.close()
