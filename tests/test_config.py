from pathlib import Path

import pytest

from config import CONFIG_DIR
from devices.labels import load_label_set
from devices.profiles import CameraProfile, load_profile, profile_names
from devices.schema import ConfigError, load_yaml
from tests.conftest import PRODUCT_CLASSES

# The paper's Table 1: hfov, vfov, resolution, min depth (m), max depth (m), baseline (m).
TABLE_1 = {
    "glasses": (55.1, 42.7, (640, 480), 0.35, 10.0, 0.070),
    "prgbd": (84.9, 54.5, (640, 360), 0.70, 20.0, 0.120),
    "d435": (69.4, 42.6, (640, 360), 0.25, 10.0, 0.050),
    "zedmini": (87.3, 56.5, (640, 360), 0.20, 12.0, 0.063),
}


def test_all_five_profiles_ship() -> None:
    assert set(profile_names()) >= {"glasses", "prgbd", "d435", "zedmini", "oakd"}
    for name in profile_names():
        assert load_profile(name).name == name


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_profiles_match_the_papers_table_1(name: str) -> None:
    hfov, vfov, res, lo, hi, baseline = TABLE_1[name]
    p = load_profile(name)
    assert (p.hfov_deg, p.vfov_deg, (p.width, p.height)) == (hfov, vfov, res)
    assert (p.depth.min_m, p.depth.max_m, p.depth.baseline_m) == (lo, hi, baseline)
    assert p.intrinsics().hfov_deg == pytest.approx(hfov)


def _profile_text(**changes: str) -> str:
    text = (CONFIG_DIR / "cameras" / "d435.yaml").read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    return text


def test_unknown_key_names_file_and_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(_profile_text(**{"  baseline_m: 0.05": "  baseline_mm: 50"}))
    with pytest.raises(
        ConfigError, match=r"bad.yaml: unknown key 'depth.baseline_mm'; expected one of: baseline_m"
    ):
        load_yaml(bad, CameraProfile)


def test_out_of_range_names_field_value_unit_and_range(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(_profile_text(**{"  height_m: 1.55": "  height_m: 4.0"}))
    with pytest.raises(
        ConfigError, match=r"'mount.height_m' = 4.0 m is out of range; allowed 0.3 to 2.5 m"
    ):
        load_yaml(bad, CameraProfile)


def test_wrong_type_and_bad_choice(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(_profile_text(**{"fps: 15": "fps: fast"}))
    with pytest.raises(ConfigError, match=r"'fps' = 'fast': expected a number"):
        load_yaml(bad, CameraProfile)
    bad.write_text(_profile_text(**{"worn_on: hand": "worn_on: belt"}))
    with pytest.raises(ConfigError, match=r"'mount.worn_on' = 'belt': expected one of"):
        load_yaml(bad, CameraProfile)


def test_unknown_profile_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown camera profile .kinect.; shipped: .*d435"):
        load_profile("kinect")


def test_label_set_has_the_product_classes_and_roles() -> None:
    labels = load_label_set("assist")
    for name in PRODUCT_CLASSES:
        labels.id_of(name)
    assert set(labels.role_ids("traversable")) == {
        labels.id_of(n) for n in ("road", "sidewalk", "crosswalk")
    }
    assert labels.role_ids("curb") == [labels.id_of("curb")]
    assert labels.palette()[labels.id_of("road")].tolist() == [128, 64, 128]
    with pytest.raises(KeyError, match="no class 'lawn'"):
        labels.id_of("lawn")
