"""The README's demo (`make demo`) end to end at its --quick scale: every stage really runs."""

import json

import pytest

pytestmark = pytest.mark.timeout(900)


def test_quick_demo_runs_the_whole_loop_and_writes_its_report(tmp_path):
    from lerobot_uncgrasp.demo import DemoConfig, run_demo

    report = run_demo(DemoConfig(output_dir=tmp_path / "demo", quick=True))
    text = report.read_text()
    for method in ("offline", "online epistemic adaptive", "oracle", "random"):
        assert f"| {method} |" in text, method
    results = json.loads((tmp_path / "demo" / "results" / "results.json").read_text())
    oracle = results["final"]["oracle"]
    assert 0.0 <= results["final"]["online epistemic adaptive"]["grasp_success_rate"] <= 1.0
    assert oracle["attempts"] > 0 and oracle["grasp_success_rate"] > 0.5  # the reference really grasps
    assert (tmp_path / "demo" / "results" / "curves.png").exists()
    online = tmp_path / "demo" / "online"
    assert (online / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").exists()
    assert "50 % of them on pretraining batches" in text
