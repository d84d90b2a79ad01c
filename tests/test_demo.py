"""The README's demo (`make demo`) end to end at its --quick scale, from the shipped checkpoint:
every stage really runs (evaluation, online learning on Ray, the references, the report)."""

import json

import pytest

pytestmark = [pytest.mark.timeout(900), pytest.mark.xdist_group("ray")]  # starts Ray: see test_online_run.py


def test_quick_demo_runs_the_whole_loop_from_the_shipped_policy_and_writes_its_report(tmp_path):
    from lerobot_uncgrasp.demo import ONLINE_METHOD, PAPER_SCALE_METHOD, DemoConfig, run_demo
    from lerobot_uncgrasp.hub.shipped import SHIPPED_OFFLINE_MV_96_14K

    cfg = DemoConfig(output_dir=tmp_path / "demo", quick=True, camera_height=120, camera_width=160)
    assert cfg.policy_path == SHIPPED_OFFLINE_MV_96_14K
    report = run_demo(cfg)
    text = report.read_text()
    assert "pretrained/offline-mv-n3-96x128-mixed-14k" in text  # HF_HUB_OFFLINE=1 in the tests: the shipped copy
    for method in ("offline", ONLINE_METHOD, PAPER_SCALE_METHOD, "labels", "oracle", "random"):
        assert f"| {method} |" in text, method
    assert "Online learning changed grasp success by" in text and "Online learning changed clearing by" in text
    assert cfg.task == "transparent" and "10 transparent objects" not in text and "4 transparent objects" in text
    assert "50 % of the learner steps on the pretraining frames of 2 bins" in text  # the regime that gains
    assert (tmp_path / "demo" / "frames" / "meta" / "info.json").is_file()
    assert "pretrained/epistemic-adaptive-mv-n3-96x128-14k" in text  # the paper-scale online policy, shipped too
    results = json.loads((tmp_path / "demo" / "results" / "results.json").read_text())
    final = results["final"]
    assert 0.0 <= final[ONLINE_METHOD]["grasp_success_rate"] <= 1.0
    assert final["oracle"]["attempts"] > 0 and final["oracle"]["grasp_success_rate"] > 0.5  # the reference grasps
    for png in ("curves.png", "final.png", "per_class.png"):
        assert (tmp_path / "demo" / "results" / png).exists(), png
    assert "before: ![before](eval/offline/maps/" in text and "after 12 steps: ![after](eval/online_curve/" in text
    online = tmp_path / "demo" / "online"
    assert (online / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").exists()


@pytest.mark.parametrize("field, value", [("task", "glassware"), ("workers", 0), ("eval_scene_seeds", [])])
def test_the_demo_refuses_a_bad_setting_before_it_starts(tmp_path, field, value):
    from lerobot_uncgrasp.demo import DemoConfig

    with pytest.raises(ValueError, match=field):
        DemoConfig(output_dir=tmp_path, quick=True, **{field: value})
