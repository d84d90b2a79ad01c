"""uncgrasp uses LeRobot only through public names: no `from lerobot... import _x`, no `lerobot_module._x`,
and no assignment into a LeRobot module, outside the one adapter module (datasets/lerobot_adapter.py) and
the test that pins what it works around."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ADAPTER = ROOT / "lerobot_uncgrasp" / "datasets" / "lerobot_adapter.py"
# The adapter, the test that pins the LeRobot behaviour it works around, and this file's own examples.
ALLOWED = {ADAPTER, ROOT / "tests" / "test_lerobot_adapter.py", Path(__file__).resolve()}


def private_lerobot_uses(source: str) -> list[str]:
    tree = ast.parse(source)
    lerobot_names: set[str] = set()  # local names bound to a LeRobot module or object
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "lerobot":
            for alias in node.names:
                if alias.name.startswith("_"):
                    found.append(f"line {node.lineno}: from {node.module} import {alias.name}")
                lerobot_names.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "lerobot":
                    lerobot_names.add((alias.asname or alias.name).split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in lerobot_names:
                if node.attr.startswith("_") and not node.attr.startswith("__"):
                    found.append(f"line {node.lineno}: {base.id}...{node.attr}")
                if isinstance(getattr(node, "ctx", None), ast.Store):
                    found.append(f"line {node.lineno}: assigns {base.id}...{node.attr}")
    return found


def test_the_checker_sees_private_names_and_patches():
    src = "from lerobot.processor import converters as c\nfrom lerobot.x import _y\nc._KEYS = 1\nc.public = 2\n"
    found = private_lerobot_uses(src)
    assert any("_y" in f for f in found) and any("_KEYS" in f for f in found) and any("assigns c...public" in f for f in found)
    assert private_lerobot_uses("from lerobot.datasets.lerobot_dataset import LeRobotDataset\nLeRobotDataset.create\n") == []


@pytest.mark.parametrize("folder", ["lerobot_uncgrasp", "lerobot_policy_uncgrasp", "benchmarks", "tests", "docs"])
def test_no_private_lerobot_name_outside_the_adapter(folder):
    offenders = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        if path in ALLOWED:
            continue
        found = private_lerobot_uses(path.read_text())
        if found:
            offenders[str(path.relative_to(ROOT))] = found
    assert not offenders, f"private LeRobot names or patches outside {ADAPTER.name}: {offenders}"
