"""Benchmark loaders on the real sequences of ../shared/data (skipped where that folder is absent)."""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from htnn.datasets import (
    DTB70,
    OTB,
    OTB50,
    OTB100,
    VOT2015,
    LayoutError,
    LayoutWarning,
    UAV123_10fps,
    load_dataset,
    open_sequence,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data"

pytestmark = pytest.mark.skipif(
    not DATA.is_dir(), reason="../shared/data not present (a fresh clone has no shared data)"
)

# (frames, first box) read by hand from each groundtruth_rect.txt (first line) and the README.
OTB_EXPECTED = {
    "Bird2": (99, [82, 218, 69, 73]),
    "Bolt2": (293, [269, 75, 34, 64]),
    "Crossing": (120, [205, 151, 17, 50]),
    "Diving": (215, [177, 51, 21, 129]),
    "Dog": (127, [74, 86, 56, 48]),
    "DragonBaby": (113, [160, 83, 56, 65]),
    "Dudek": (20, [123, 87, 132, 176]),
    "Girl": (500, [57, 21, 31, 45]),
    "MotorRolling": (164, [117, 68, 122, 125]),
    "Surfer": (376, [275, 137, 23, 26]),
    "Vase": (271, [139, 90, 45, 59]),
    "Woman": (597, [213, 121, 21, 95]),
    "Bird1": (408, [450, 91, 31, 37]),
    "Car1": (1020, [23, 88, 66, 55]),
    "CarScale": (252, [6, 166, 42, 26]),
    "Couple": (140, [51, 47, 25, 62]),
    "Deer": (71, [306, 5, 95, 65]),
    "Dog1": (1350, [139, 112, 51, 36]),
    "Jogging-1": (307, [111, 98, 25, 101]),
    "Jogging-2": (307, [180, 79, 37, 114]),
    "KiteSurf": (84, [204, 41, 23, 30]),
    "Toy": (271, [152, 102, 40, 67]),
}

# OTB-50 (TB-50, Wu et al. 2015) members among the sequences above, by hand from the benchmark's list.
OTB50_PRESENT = {
    "Bird1", "Car1", "CarScale", "Couple", "Deer", "Diving", "DragonBaby", "Dudek", "Girl", "MotorRolling",
    "Surfer", "Woman",
}  # fmt: skip

# the README's attribute table
README_ATTRIBUTES = {
    "Crossing": "SV DEF BC",
    "Bird2": "OPR OCC DEF FM IPR",
    "Dog": "OPR SV DEF",
    "Girl": "OPR SV OCC IPR",
    "Vase": "SV FM IPR",
    "MotorRolling": "IV SV MB FM IPR BC",
    "Diving": "SV DEF IPR",
    "DragonBaby": "OPR SV OCC MB FM IPR OV",
    "Bolt2": "DEF BC",
    "Surfer": "OPR SV FM IPR LR",
    "Woman": "IV OPR SV OCC DEF MB FM",
    "Bird1": "DEF FM OV",
    "Car1": "IV SV BC LR",
    "CarScale": "SV OCC FM IPR OPR",
    "Couple": "SV DEF FM OPR BC",
    "Deer": "MB FM IPR BC",
    "Dog1": "SV IPR OPR",
    "Jogging-1": "OCC DEF OPR",
    "Jogging-2": "OCC DEF OPR",
    "KiteSurf": "IV OCC IPR OPR",
    "Toy": "SV FM IPR OPR",
}


@pytest.fixture(scope="module")
def otb() -> OTB:
    return OTB(DATA / "OTB")


def _load_quiet(ds, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LayoutWarning)
        return ds[name]


def _otb_names_on_disk() -> set[str]:
    """Every OTB sequence on disk, named as OTB names them: ``<Seq>`` or ``<Seq>-<k>`` per target."""
    names: set[str] = set()
    for folder in (DATA / "OTB").iterdir():
        if (folder / "groundtruth_rect.txt").is_file():
            names.add(folder.name)
        names |= {f"{folder.name}-{a.name.split('.')[1]}" for a in folder.glob("groundtruth_rect.*.txt")}
    return names


def test_otb_generic_lists_every_sequence_on_disk(otb: OTB) -> None:
    assert set(otb.names) == _otb_names_on_disk()
    assert len(otb) == len(otb.names)
    assert set(OTB_EXPECTED) <= set(otb.names)


def test_jogging_two_targets_are_two_sequences(otb: OTB) -> None:
    one, two = otb["Jogging-1"], otb["Jogging-2"]
    assert one.frame_paths == two.frame_paths  # one image folder, two annotations
    assert not np.array_equal(one.init_box, two.init_box)


@pytest.mark.parametrize("name", sorted(OTB_EXPECTED))
def test_otb_count_and_first_box(otb: OTB, name: str) -> None:
    seq = _load_quiet(otb, name)
    n, first = OTB_EXPECTED[name]
    assert len(seq) == n == len(seq.boxes)
    np.testing.assert_array_equal(seq.init_box, first)
    assert np.isfinite(seq.boxes).all()
    assert all(p.is_file() for p in seq.frame_paths)


def test_otb_tab_and_comma_delimiters(otb: OTB) -> None:
    np.testing.assert_array_equal(otb["Crossing"].boxes[1], [202, 150, 19, 49])  # tab separated
    np.testing.assert_array_equal(otb["Dog"].boxes[1], [74, 88, 55, 43])  # tab + CRLF
    np.testing.assert_array_equal(otb["Bird2"].boxes[1], [86, 216, 69, 73])  # comma


def test_diving_official_range_drops_extra_images(otb: OTB) -> None:
    assert len(list((DATA / "OTB" / "Diving" / "img").glob("*.jpg"))) == 231
    seq = otb["Diving"]
    assert len(seq) == 215
    assert seq.frame_paths[-1].name == "0215.jpg"


def test_dudek_truncated_copy_is_clipped_with_warning(otb: OTB) -> None:
    with pytest.warns(LayoutWarning, match=r"Dudek.*1-1145.*20"):
        seq = otb["Dudek"]
    assert len(seq) == 20


@pytest.mark.parametrize("name", ["Vase", "Dudek", "Car1", "Dog1", "Toy"])
def test_grayscale_frames_come_out_three_channel(otb: OTB, name: str) -> None:
    seq = _load_quiet(otb, name)
    raw = cv2.imread(str(seq.frame_paths[0]), cv2.IMREAD_UNCHANGED)
    assert raw.ndim == 2  # the file really is grayscale
    frame = seq.frame(0)
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_girl_frame_size(otb: OTB) -> None:
    assert otb["Girl"].frame(0).shape == (96, 128, 3)


@pytest.mark.parametrize("name", sorted(README_ATTRIBUTES))
def test_otb_attributes_match_readme(otb: OTB, name: str) -> None:
    assert set(otb[name].attributes) == set(README_ATTRIBUTES[name].split())


def test_official_versions_skip_absent_sequences() -> None:
    otb100 = OTB100(DATA / "OTB")
    on_disk = _otb_names_on_disk()
    assert set(otb100.names) == on_disk  # every sequence here is a TB-100 sequence
    assert len(otb100.names) + len(otb100.missing) == 100
    otb50 = OTB50(DATA / "OTB")
    assert OTB50_PRESENT <= set(otb50.names) <= on_disk
    assert len(otb50.names) + len(otb50.missing) == 50
    with pytest.raises(LayoutError, match=r"Basketball.*OTB[/\\]Basketball"):
        otb50["Basketball"]
    with pytest.raises(KeyError):
        otb50["Bird2"]  # present on disk but not an OTB-50 sequence


def test_vot2015_lists_its_list_txt() -> None:
    listed = (DATA / "VOT2015" / "list.txt").read_text().split()
    assert VOT2015(DATA / "VOT2015").names == listed
    assert {"bag", "ball2", "motocross1"} <= set(listed)


# (frames, first polygon's axis-aligned min/max box) by hand from each groundtruth.txt's first line
VOT_EXPECTED = {
    "ball2": (41, [529.0, 48.0, 19.0, 20.0]),
    "motocross1": (164, [106.5, 68.5, 130.0, 125.0]),
}


@pytest.mark.parametrize("name", sorted(VOT_EXPECTED))
def test_vot2015_count_and_first_box(name: str) -> None:
    n, minmax = VOT_EXPECTED[name]
    seq = VOT2015(DATA / "VOT2015", box_mode="minmax")[name]
    assert len(seq) == n == len(seq.boxes)
    np.testing.assert_allclose(seq.init_box, minmax, atol=1e-9)
    assert np.isfinite(seq.boxes).all()


def test_vot2015_bag_polygon_to_box() -> None:
    ds = VOT2015(DATA / "VOT2015")
    seq = ds["bag"]
    assert len(seq) == 196
    # first polygon: 291.827,203.603,396.382,264.289,442.173,185.397,337.618,124.711
    # min/max box by hand: x 291.827..442.173, y 124.711..264.289
    minmax = VOT2015(DATA / "VOT2015", box_mode="minmax")["bag"].init_box
    np.testing.assert_allclose(minmax, [291.827, 124.711, 150.346, 139.578], atol=1e-9)
    # area-preserving by hand: centre (367.0, 194.5); |p1p2| = 120.890, |p2p3| = 91.218,
    # s = sqrt(11027.3 / 20985.0) = 0.72491, w = s * 150.346 + 1 = 109.987, h = s * 139.578 + 1 = 102.181
    box = seq.init_box
    np.testing.assert_allclose(box, [312.0065, 143.4094, 109.9870, 102.1812], atol=2e-3)
    assert box[0] + box[2] / 2 == pytest.approx(367.0)
    assert box[1] + box[3] / 2 == pytest.approx(194.5)
    assert seq.extra["polygon"].shape == (196, 8)
    assert seq.frame(0).shape[2] == 3


def test_dtb70_mountainbike6() -> None:
    seq = DTB70(DATA / "DTB70")["MountainBike6"]
    assert len(seq) == 81 == len(seq.boxes)
    np.testing.assert_array_equal(seq.init_box, [618, 329, 53, 46])
    assert seq.frame(0).shape == (720, 1280, 3)


def test_dtb70_surfing06_half_pixels() -> None:
    seq = DTB70(DATA / "DTB70")["Surfing06"]
    assert len(seq) == 106
    np.testing.assert_array_equal(
        seq.boxes[:3], [[725, 304, 41, 60], [722.5, 308, 41, 60], [720, 312.5, 42, 61]]
    )
    assert seq.frame(0).shape == (720, 1280, 3)


# (frames, first box) by hand from each anno/UAV123_10fps/<seq>.txt
UAV_EXPECTED = {
    "boat5": (169, [541, 296, 188, 130]),
    "truck2": (129, [1152, 503, 45, 17]),
    "wakeboard7": (67, [623, 299, 11, 38]),
}


@pytest.mark.parametrize("name", sorted(UAV_EXPECTED))
def test_uav123_10fps_count_first_box_and_frame_rate(name: str) -> None:
    ds = UAV123_10fps(DATA / "UAV123_10fps")
    n, first = UAV_EXPECTED[name]
    seq = ds[name]
    assert len(seq) == n and seq.fps == 10.0
    np.testing.assert_array_equal(seq.init_box, first)
    assert seq.frame(0).shape == (720, 1280, 3)


def test_uav123_10fps_lists_every_annotated_sequence() -> None:
    annotated = {p.stem for p in (DATA / "UAV123_10fps/anno/UAV123_10fps").glob("*.txt")}
    assert set(UAV123_10fps(DATA / "UAV123_10fps").names) == annotated


def test_uav123_10fps_wakeboard7() -> None:
    seq = UAV123_10fps(DATA / "UAV123_10fps")["wakeboard7"]
    assert len(seq) == 67 and seq.fps == 10.0
    np.testing.assert_array_equal(seq.init_box, [623, 299, 11, 38])
    np.testing.assert_array_equal(seq.boxes[-1], [940, 303, 30, 52])
    # this copy of wakeboard7 has no NaN rows; NaN rows are checked on a fake folder in test_datasets_layouts
    raw = (DATA / "UAV123_10fps/anno/UAV123_10fps/wakeboard7.txt").read_text().lower()
    assert np.isnan(seq.boxes).any() == ("nan" in raw)


@pytest.mark.parametrize(
    ("rel", "name", "n", "first"),
    [
        ("OTB/Bird2", "Bird2", 99, [82, 218, 69, 73]),
        ("OTB/Diving", "Diving", 215, [177, 51, 21, 129]),
        ("VOT2015/bag", "bag", 196, None),
        ("UAV123_10fps/data_seq/UAV123_10fps/wakeboard7", "wakeboard7", 67, [623, 299, 11, 38]),
        ("DTB70/Surfing06", "Surfing06", 106, [725, 304, 41, 60]),
    ],
)
def test_open_sequence_real(rel: str, name: str, n: int, first) -> None:
    seq = open_sequence(DATA / rel)
    assert seq.name == name and len(seq) == n
    if first is not None:
        np.testing.assert_array_equal(seq.init_box, first)
    else:
        np.testing.assert_allclose(seq.init_box, VOT2015(DATA / "VOT2015")["bag"].init_box)


def test_load_dataset_real() -> None:
    assert set(load_dataset("otb", DATA / "OTB").names) == _otb_names_on_disk()
    assert load_dataset("OTB100", DATA / "OTB").name == "OTB100"
    assert load_dataset("vot2015", DATA / "VOT2015").names == VOT2015(DATA / "VOT2015").names
    dtb_folders = {d.name for d in (DATA / "DTB70").iterdir() if (d / "img").is_dir()}
    assert set(load_dataset("dtb70", DATA / "DTB70").names) == dtb_folders
    annotated = {p.stem for p in (DATA / "UAV123_10fps/anno/UAV123_10fps").glob("*.txt")}
    assert set(load_dataset("uav123_10fps", DATA / "UAV123_10fps").names) == annotated


def test_the_dev_benchmark_counts_each_target_and_leaves_out_the_smoke_copy() -> None:
    """Every sequence folder is an entry, Jogging once per target, Dudek (a 20-frame copy) none."""
    dev = load_dataset("dev", DATA)
    folders = [p for p in (DATA / "OTB").iterdir() if (p / "img").is_dir()]
    folders += [DATA / "VOT2015" / n for n in (DATA / "VOT2015" / "list.txt").read_text().split()]
    folders += [p for p in (DATA / "DTB70").iterdir() if (p / "img").is_dir()]
    folders += list((DATA / "UAV123_10fps/data_seq/UAV123_10fps").iterdir())
    expected = {p.name for p in folders} - {"Dudek", "Jogging"} | {"Jogging-1", "Jogging-2"}
    assert set(dev.names) == expected and len(dev) == len(expected)
    assert dev["Jogging-2"].init_box.tolist() == [180, 79, 37, 114]
    # each sequence names its source benchmark (DTB70's folders are read in OTB's layout)
    sources = {n: dev[n].dataset for n in dev.names}
    assert set(sources.values()) == {"OTB", "VOT2015", "DTB70", "UAV123_10fps"}
    assert all((dev[n].fps == 10.0) == (s == "UAV123_10fps") for n, s in sources.items())
