"""``tools/reference_boxes.py compare``: the before/after identity check over runs on disk."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "reference_boxes.py"


@pytest.fixture(scope="module")
def tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("reference_boxes", TOOL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run_dir(
    root: Path,
    folder: str,
    tracker: str,
    boxes: dict[str, str],
    *,
    branch_key: str = "ann",
    stride: int = 1,
    given: dict | None = None,
) -> Path:
    """A result-store tracker directory: its config.json and one box file per sequence."""
    d = root / folder
    d.mkdir(parents=True)
    cfg = {
        "tracker": {"name": tracker},
        "resolved": {"config": {branch_key: {"precision": "fp32"}}},
        "params_given": given if given is not None else {"precision": "fp32"},
        "dataset": {"name": "dev", "stride": stride},
    }
    (d / "config.json").write_text(json.dumps(cfg))
    for name, text in boxes.items():
        (d / f"{name}.txt").write_text(text)
    return d


BOXES = {"Bird2": "1.000,2.000,3.000,4.000\n1.500,2.000,3.000,4.000\n", "Deer": "5.000,6.000,7.000,8.000\n"}


def test_identical_runs_pass_across_config_layouts_and_several_after_folders(tool, tmp_path, capsys) -> None:
    before = tmp_path / "before"
    dudek = {"Dudek": "1.000,1.000,1.000,1.000\n"}
    _run_dir(before, "siamfc", "siamfc", {**BOXES, **dudek}, branch_key="siamfc")  # an older commit's layout
    _run_dir(before, "htnn", "htnn", BOXES, branch_key="siamfc")
    cache, extra = tmp_path / "cache", tmp_path / "extra"
    _run_dir(cache, "e18d", "siamfc", BOXES)
    _run_dir(cache, "0aa1", "htnn", BOXES, stride=2)  # another stride: not the run compared
    _run_dir(extra, "htnn", "htnn", BOXES)
    _run_dir(extra, "siamfc", "siamfc", dudek)  # a sequence outside the cache's dataset
    status = tool.main(
        [
            "compare",
            "--before",
            str(before),
            "--after",
            str(cache),
            str(extra),
            "--trackers",
            "siamfc",
            "htnn",
        ]
    )
    assert status == 0
    assert "5 of 5 box tracks identical" in capsys.readouterr().out


def test_a_changed_box_and_a_missing_sequence_fail(tool, tmp_path, capsys) -> None:
    before, after = tmp_path / "before", tmp_path / "after"
    _run_dir(before, "siamfc", "siamfc", {**BOXES, "Dudek": "1.000,1.000,1.000,1.000\n"})
    changed = dict(BOXES, Bird2=BOXES["Bird2"].replace("1.500", "1.501"))
    _run_dir(after, "siamfc", "siamfc", changed)
    status = tool.main(["compare", "--before", str(before), "--after", str(after), "--trackers", "siamfc"])
    out = capsys.readouterr().out
    assert status == 1
    assert "DIFFERS  siamfc/Bird2: first at frame 1" in out
    assert "MISSING  siamfc/Dudek" in out
    assert "1 of 3 box tracks identical" in out


def test_a_run_with_other_parameters_is_not_compared(tool, tmp_path, capsys) -> None:
    before, after = tmp_path / "before", tmp_path / "after"
    _run_dir(before, "htnn", "htnn", BOXES)
    _run_dir(after, "htnn", "htnn", BOXES, given={"precision": "fp32", "lambda": 0.5})
    status = tool.main(["compare", "--before", str(before), "--after", str(after), "--trackers", "htnn"])
    assert status == 1
    assert "MISSING  htnn: no stride-1 fp32 default run" in capsys.readouterr().out
    assert tool.main(["compare", "--before", str(before), "--after", str(tmp_path / "nowhere")]) == 2
