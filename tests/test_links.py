"""Every relative link in README.md and docs/**/*.md points at a file or folder a new user gets:
one in the repository (tracked by git, so results left on one machine do not count)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from urllib.parse import unquote

REPO = Path(__file__).resolve().parents[1]
# [text](target) and ![alt](target), with an optional "title"; the target ends at whitespace or ")".
LINK = re.compile(r"!?\[[^\]]*\]\(\s*(?:<([^>]+)>|([^)\s]+))(?:\s+\"[^\"]*\")?\s*\)")


def documents() -> list[Path]:
    docs = REPO / "docs"
    return [REPO / "README.md", *(sorted(docs.rglob("*.md")) if docs.is_dir() else [])]


def relative_links(text: str) -> list[str]:
    """The links of a Markdown text that name a place in the repository (no URL, no bare #anchor),
    without their #anchor; links inside code spans and fenced code blocks are not links."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    out = []
    for bracketed, plain in LINK.findall(text):
        target = bracketed or plain
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith(("#", "//")):
            continue  # http:, https:, mailto:, ... or an anchor in the same page
        out.append(unquote(target.split("#", 1)[0]))
    return out


def repository_paths() -> set[str] | None:
    """Tracked (and staged) files, and every folder above them; None outside a git checkout."""
    try:
        listed = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return None
    paths = set()
    for name in filter(None, listed):
        parts = name.split("/")
        paths.update("/".join(parts[:i]) for i in range(1, len(parts) + 1))
    return paths


def test_the_link_finder_sees_links_and_skips_urls_anchors_and_code():
    text = ("[a](docs/a.md) ![plot](img/p.png \"title\") [b](https://x.org/y) [c](#usage) [d](<docs/with space.md>)\n"
            "`[not](a/link.md)`\n```\n[nor](this.md)\n```\n[e](../up.md#part) [f](mailto:me@x.org)")
    assert relative_links(text) == ["docs/a.md", "img/p.png", "docs/with space.md", "../up.md"]


def test_every_relative_link_in_the_readme_and_docs_resolves():
    tracked = repository_paths()
    broken = []
    for doc in documents():
        for link in relative_links(doc.read_text(encoding="utf-8")):
            target = (doc.parent / link).resolve()
            try:
                rel = target.relative_to(REPO).as_posix()
            except ValueError:
                broken.append(f"{doc.relative_to(REPO)}: {link} (outside the repository)")
                continue
            if not target.exists():
                broken.append(f"{doc.relative_to(REPO)}: {link} (no such file)")
            elif tracked is not None and rel not in tracked and rel != ".":
                broken.append(f"{doc.relative_to(REPO)}: {link} (not in the repository: `git add` it or drop the link)")
    assert not broken, "links that lead nowhere for a new user:\n" + "\n".join(broken)


def test_the_config_files_the_code_and_readme_name_exist():
    """A `configs/<name>.json` named in a docstring, a message or the README is one a user can open."""
    sources = [REPO / "README.md", REPO / "Makefile", *sorted((REPO / "lerobot_uncgrasp").rglob("*.py"))]
    named = {(src.relative_to(REPO).as_posix(), m) for src in sources if src.exists()
             for m in re.findall(r"configs/[\w.-]+\.json", src.read_text(encoding="utf-8"))}
    assert named, "the README names config files: the search must find them"
    missing = sorted(f"{src}: {name}" for src, name in named if not (REPO / name).is_file())
    assert not missing, "config files named but not in configs/:\n" + "\n".join(missing)
