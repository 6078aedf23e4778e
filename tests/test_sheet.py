import copy

import pytest
import yaml

from capture4d.config import check_config
from capture4d.io import InputError
from capture4d.sheet import (
    SEQUENCE_COLUMNS,
    read_markers,
    read_sequences,
    rows_by_sequence,
    scene_is_indoor,
    sequence_row,
    write_markers,
    write_sequences,
)

GOOD = {
    "scene": "room1",
    "sequence": "walk_a",
    "indoor": True,
    "v1_start": 12,
    "v2_start": 30,
    "failed": False,
    "contacts": "[[0, 3], [200, [1.0, 2.0, 0.0]]]",
    "skills": '[[0, 100, "follow"], [120, 180, "sit"]]',
}


def _sheet(tmp_path, **changes):
    row = dict(GOOD, **changes)
    path = tmp_path / "sequences.tsv"
    write_sequences(path, [row])
    return path


def test_reads_typed_rows(tmp_path):
    row = read_sequences(_sheet(tmp_path))[0]
    assert row["indoor"] is True and row["v1_start"] == 12
    assert row["contacts"] == [
        {"frame": 0, "marker": 3, "point": None, "foot": "both"},
        {"frame": 200, "marker": None, "point": [1.0, 2.0, 0.0], "foot": "both"},
    ]
    assert row["skills"][1] == [120, 180, "sit"]
    rows = rows_by_sequence(read_sequences(tmp_path / "sequences.tsv"))
    assert sequence_row(rows, tmp_path / "sequences.tsv", "room1", "walk_a")["v2_start"] == 30
    assert scene_is_indoor(tmp_path / "sequences.tsv", "room1")


def test_contacts_say_which_foot_stands_on_the_marker(tmp_path):
    cell = (
        '[[0, 3, "left"], [10, [1.0, 2.0, 0.0], "right"], {"frame": 20, "marker": 4}, '
        '{"frame": 30, "point": [0, 1, 0], "foot": "left"}]'
    )
    contacts = read_sequences(_sheet(tmp_path, contacts=cell))[0]["contacts"]
    assert [(c["frame"], c["marker"], c["point"], c["foot"]) for c in contacts] == [
        (0, 3, None, "left"),
        (10, None, [1.0, 2.0, 0.0], "right"),
        (20, 4, None, "both"),
        (30, None, [0, 1, 0], "left"),
    ]


@pytest.mark.parametrize(
    "cell",
    [
        '[[0, 3, "middle"]]',
        '[[0, 3, "left", 1]]',
        '[{"frame": 0, "foot": "left"}]',
        '[{"frame": 0, "marker": 1, "point": [0, 0, 0]}]',
        '[{"frame": 0, "marker": 1, "feet": "left"}]',
        "[[0]]",
        '[["x", 0]]',
    ],
)
def test_bad_contacts_name_the_contact(tmp_path, cell):
    with pytest.raises(InputError, match=r"\(scene 'room1', sequence 'walk_a'\), field 'contacts\[0\]"):
        read_sequences(_sheet(tmp_path, contacts=cell))


def test_empty_sync_index_means_not_annotated(tmp_path):
    assert read_sequences(_sheet(tmp_path, v1_start=None))[0]["v1_start"] is None


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("v1_start", "-3", r"field 'v1_start': -3 is less than the minimum of 0"),
        ("v2_start", "ten", r"field 'v2_start': expected a whole frame index or empty, got 'ten'"),
        ("indoor", "maybe", r"field 'indoor': expected true or false, got 'maybe'"),
        ("skills", '[[0, 10, "dance"]]', r"field 'skills\[0\]\[2\]': 'dance' is not one of"),
        ("skills", '[[50, 10, "sit"]]', r"field 'skills\[0\]': sit segment ends \(frame 10\) before it starts"),
        ("contacts", "[[0, 3", r"field 'contacts': not valid JSON"),
        ("scene", "my room", r"field 'scene': 'my room' does not match"),
    ],
)
def test_bad_cells_name_file_line_scene_sequence_and_field(tmp_path, field, value, message):
    path = _sheet(tmp_path, **{field: value})
    with pytest.raises(InputError, match=message) as err:
        read_sequences(path)
    text = str(err.value)
    assert str(path) in text and "line 2" in text and "sequence 'walk_a'" in text
    if field != "scene":
        assert "(scene 'room1', sequence 'walk_a')" in text


def test_missing_column_and_duplicate_rows(tmp_path):
    path = tmp_path / "sequences.tsv"
    path.write_text("\t".join(c for c in SEQUENCE_COLUMNS if c != "skills") + "\n")
    with pytest.raises(InputError, match=r"missing columns \['skills'\]"):
        read_sequences(path)
    write_sequences(path, [GOOD, GOOD])
    with pytest.raises(InputError, match="appears twice"):
        read_sequences(path)


def test_markers(tmp_path):
    path = tmp_path / "markers.tsv"
    write_markers(path, [{"scene": "room1", "id": 0, "x": 1.0, "y": 2.0, "z": 0.0}])
    assert read_markers(path)[0]["x"] == 1.0
    path.write_text("scene\tid\tx\ty\tz\nroom1\t0\t1.0\tnorth\t0\n")
    with pytest.raises(InputError, match=r"line 2 \(scene 'room1'\), field 'y': expected a number"):
        read_markers(path)


@pytest.fixture(scope="module")
def default_config():
    from capture4d.schema import SCHEMA_DIR

    return yaml.safe_load((SCHEMA_DIR.parent / "config.yaml").read_text())


def test_default_config_is_valid(default_config):
    check_config(copy.deepcopy(default_config))


@pytest.mark.parametrize(
    "path, value, message",
    [
        (("scene", "tsdf", "voxel_m"), "fine", r"field 'scene.tsdf.voxel_m': 'fine' is not of type 'number'"),
        (("scene", "colmap", "matcher"), "vocab", r"field 'scene.colmap.matcher': 'vocab' is not one of"),
        (("scene", "tsdf", "sdf_trunc_m"), 0.01, r"field 'scene.tsdf.sdf_trunc_m': must be at least twice voxel_m"),
        (("demo", "scan_frames"), 2, r"field 'demo.scan_frames': 2 is less than the minimum of 4"),
    ],
)
def test_bad_config_names_the_field(default_config, path, value, message):
    config = copy.deepcopy(default_config)
    node = config
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    with pytest.raises(InputError, match=message):
        check_config(config, "config.yaml")


def test_misspelt_config_key_is_refused(default_config):
    config = copy.deepcopy(default_config)
    config["scene"] = {"tsdf": {"voxel": 0.02}}
    with pytest.raises(InputError, match=r"field 'scene.tsdf': Additional properties are not allowed \('voxel'"):
        check_config(config, "config.yaml")
