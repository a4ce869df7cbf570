"""Morphology analysis and robot-file validation (docs/atron.md §1-2, docs/model.md §6).

No simulator is imported: the geometry alone must give the reference connections
and rigid groups of the reference analysis tests/data/atron/robots.json.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import data_json

from fgrn_warp.errors import ConfigError
from fgrn_warp.robot.morphology import (
    ORIENTATION_NAMES,
    ROBOTS_DIR,
    analyse,
    available_robots,
    load_robot,
    module_inputs,
    named_orientation,
    orientation_name,
    robot_from_dict,
)

ROBOTS = ["two_wheeler", "quadruped", "crawler", "crawler_both_arms_down"]


@pytest.fixture(scope="module")
def reference():
    return data_json("atron/robots.json")["robots"]


def test_all_robot_files_present():
    assert set(ROBOTS) <= set(available_robots())


@pytest.mark.parametrize("robot", ROBOTS)
def test_geometry_matches_reference(robot, reference):
    ref = reference[robot]
    spec = load_robot(robot)
    morph = analyse(spec)
    assert morph.module_names == [m["name"] for m in ref["modules"]]
    for mod, rm in zip(spec.modules, ref["modules"]):
        assert list(mod.lattice) == rm["lattice"]
        q = np.asarray(rm["quat_wxyz"]) / np.linalg.norm(rm["quat_wxyz"])
        assert abs(abs(float(np.dot(q, mod.quat_wxyz))) - 1.0) < 1e-5, mod.name
    np.testing.assert_allclose(morph.axes, [m["axis"] for m in ref["modules"]], atol=1e-5)
    # Connections as unordered pairs of (module, connector) ends.
    got = {frozenset([(a, ka), (b, kb)]) for a, ka, b, kb in morph.connections}
    want = {frozenset([(a, ka), (b, kb)]) for a, ka, b, kb in ref["connections"]}
    assert got == want
    for i, rm in enumerate(ref["modules"]):
        assert sorted(np.nonzero(morph.mated[i])[0].tolist()) == rm["mated_connectors"], rm["name"]
    assert {frozenset(g) for g in morph.rigid_groups} == {frozenset(g) for g in ref["rigid_groups"]}


@pytest.mark.parametrize("robot", ROBOTS)
def test_articulation_is_tree(robot):
    morph = analyse(load_robot(robot))
    assert morph.n_groups == morph.n_modules + 1
    assert sorted(morph.joint_order) == list(range(morph.n_modules))
    seen = {morph.root_group}
    for i in morph.joint_order:  # parents come before children
        assert morph.joint_parent[i] in seen
        assert morph.joint_child[i] not in seen
        seen.add(morph.joint_child[i])
        side = 1 if morph.joint_child_is_south[i] else 0
        assert morph.hemisphere_group[2 * i + side] == morph.joint_child[i]
        assert morph.hemisphere_group[2 * i + 1 - side] == morph.joint_parent[i]


def test_module_inputs():
    morph = analyse(load_robot("crawler"))
    x = module_inputs(morph, True)
    assert x.dtype == np.float32 and x.shape == (5, 10)
    assert np.all(x[:, 0] == 1)
    np.testing.assert_array_equal(x[:, 1:9], morph.mated.astype(np.float32))
    # Spine and shoulders lie horizontal (tilt 1/2), arms point up the z axis (tilt 0).
    np.testing.assert_allclose(x[:, 9], [0.5, 0.5, 0.5, 0.0, 0.0], atol=1e-6)
    fl2 = morph.module_index("fl2")
    np.testing.assert_array_equal(x[fl2, 1:9], [1, 0, 0, 0, 0, 0, 0, 0])
    assert module_inputs(morph, False).shape == (5, 9)


def test_named_orientations_are_distinct_lattice_rotations():
    qs = np.array([named_orientation(n) for n in ORIENTATION_NAMES])
    assert len(qs) == 24
    overlap = np.abs(qs @ qs.T)
    assert np.all(overlap[~np.eye(24, dtype=bool)] < 0.99)
    for n in ORIENTATION_NAMES:
        assert orientation_name(named_orientation(n)) == n
        assert orientation_name(-named_orientation(n)) == n


# --- validation: every error names file, module and field ---------------------------
def _quadruped() -> dict:
    return yaml.safe_load((ROBOTS_DIR / "quadruped.yaml").read_text())


def _module(d: dict, name: str) -> dict:
    return next(m for m in d["modules"] if m["name"] == name)


def _raises(d: dict, *fragments: str, tmp_path: Path):
    path = tmp_path / "bad_robot.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError) as exc:
        load_robot(path)
    msg = str(exc.value)
    assert str(path) in msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_error_overlap(tmp_path):
    d = _quadruped()
    _module(d, "y4")["lattice"] = [1, 0, 0]  # between the hips, 0.08 m from x1
    _raises(d, "'y4'", "overlaps", "lattice", tmp_path=tmp_path)


def test_error_male_male(tmp_path):
    d = _quadruped()
    # Spinning leg y1 by 90 deg puts male connector 6 where female 7 mated x1's male 2.
    _module(d, "y1")["orientation"] = "+z/90"
    _raises(d, "'y1'", "male on male", "orientation", tmp_path=tmp_path)


def test_error_female_female(tmp_path):
    d = _quadruped()
    # y2 mates x2's female connector 1 with male 6; the spin gives it female 7 there.
    _module(d, "y2")["orientation"] = "+z/270"
    _raises(d, "'y2'", "female on female", tmp_path=tmp_path)


def test_error_in_pieces(tmp_path):
    d = _quadruped()
    _module(d, "y4")["lattice"] = [6, 0, -1]
    _raises(d, "'y4'", "connected to nothing", tmp_path=tmp_path)


def test_error_two_disconnected_parts(tmp_path):
    d = {
        "modules": [
            {"name": "a1", "lattice": [0, 0, 0], "orientation": "+x/90"},
            {"name": "a2", "lattice": [1, 1, 0], "orientation": "-y/90"},
            {"name": "b1", "lattice": [6, 0, 0], "orientation": "+x/90"},
            {"name": "b2", "lattice": [7, 1, 0], "orientation": "-y/90"},
        ]
    }
    _raises(d, "robot in pieces", tmp_path=tmp_path)


@pytest.mark.parametrize(
    "where,field",
    [("robot", "colour"), ("module", "colour"), ("overrides", "colour")],
)
def test_error_unknown_field(tmp_path, where, field):
    d = _quadruped()
    if where == "robot":
        d[field] = "red"
        frag = "robot"
    elif where == "module":
        _module(d, "x3")[field] = "red"
        frag = "'x3'"
    else:
        d["overrides"] = {field: 1.0}
        frag = "overrides"
    _raises(d, frag, "unknown field", field, tmp_path=tmp_path)


@pytest.mark.parametrize("field", ["name", "lattice", "orientation"])
def test_error_missing_field(tmp_path, field):
    d = _quadruped()
    del d["modules"][2][field]
    _raises(d, "missing field", field, tmp_path=tmp_path)


def test_error_missing_modules(tmp_path):
    _raises({"name": "empty"}, "missing field 'modules'", tmp_path=tmp_path)


def test_error_non_unit_quaternion(tmp_path):
    d = _quadruped()
    _module(d, "x2")["orientation"] = [0.5, 0.5, -0.653284, 0.653284]
    _raises(d, "'x2'", "orientation", "not unit", tmp_path=tmp_path)


def test_quaternion_orientation_accepted():
    d = _quadruped()
    _module(d, "x2")["orientation"] = [0.270593, 0.270593, -0.653284, 0.653284]
    morph = analyse(robot_from_dict(d))
    assert len(morph.connections) == 8


def test_error_unknown_orientation_name(tmp_path):
    d = _quadruped()
    _module(d, "x2")["orientation"] = "+w/45"
    _raises(d, "'x2'", "orientation", "unknown lattice orientation", tmp_path=tmp_path)


def test_error_bad_lattice_and_duplicate(tmp_path):
    d = _quadruped()
    _module(d, "x2")["lattice"] = [1.5, 1, 0]
    _raises(d, "'x2'", "field 'lattice[0]' must be an integer, got 1.5", tmp_path=tmp_path)
    _module(d, "x2")["lattice"] = [1, 0]
    _raises(d, "'x2'", "field 'lattice' must be a list of 3, got [1, 0]", tmp_path=tmp_path)
    d = _quadruped()
    _module(d, "x2")["name"] = "x1"
    _raises(d, "'x1'", "duplicate", tmp_path=tmp_path)


def test_error_weld_loop(tmp_path):
    d = _quadruped()
    # A module under the hip ring whose two hemispheres both weld to the ring.
    d["modules"].append({"name": "extra", "lattice": [1, 0, -1], "orientation": "+x/0"})
    _raises(d, "'extra'", "closed loop", tmp_path=tmp_path)


def test_error_kinematic_loop(tmp_path):
    d = {
        "modules": [
            {"name": "m0", "lattice": [0, 0, 0], "orientation": "+x/90"},
            {"name": "m1", "lattice": [1, 0, 1], "orientation": "+x/0"},
            {"name": "m2", "lattice": [1, -1, 0], "orientation": "+x/0"},
            {"name": "m3", "lattice": [2, 0, 0], "orientation": "+x/90"},
        ]
    }
    _raises(d, "kinematic loop", tmp_path=tmp_path)


def test_error_bad_override(tmp_path):
    d = _quadruped()
    d["overrides"] = {"torque": -1}
    _raises(d, "overrides", "field 'torque' must be > 0", tmp_path=tmp_path)


def test_overrides_applied():
    d = _quadruped()
    d["overrides"] = {"mass": 1.0, "torque": 2.0, "speed": 0.5, "radius": 0.054}
    spec = robot_from_dict(d)
    assert (spec.mass, spec.torque, spec.speed, spec.radius) == (1.0, 2.0, 0.5, 0.054)


def test_unknown_robot_name():
    with pytest.raises(ConfigError, match="packaged robots"):
        load_robot("no_such_robot")


def test_morphology_imports_no_simulator():
    import subprocess

    code = (
        "import sys; import fgrn_warp.robot.morphology as m; m.analyse(m.load_robot('crawler'));"
        "bad=[k for k in ('warp','newton','mujoco','mujoco_warp') if k in sys.modules]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_snake_is_a_chain_of_seven_modules_lying_on_the_floor():
    """snake7 (docs/robots.md, "The snake"): each module north-mated to the one before and
    south-mated to the one after, every hinge axis horizontal, eight bodies in a row."""
    morph = analyse(load_robot("snake7"))
    names = morph.module_names
    assert names == [f"m{k}" for k in range(1, 8)]
    assert len(morph.connections) == 6
    for a, ka, b, kb in morph.connections:
        assert names.index(b) == names.index(a) + 1
        assert ka >= 4 and kb < 4, (a, ka, b, kb)  # the earlier module's south meets the later one's north
    np.testing.assert_allclose(morph.axes[:, 2], 0.0, atol=1e-12)
    assert morph.n_groups == 8 and [len(g) for g in morph.rigid_groups].count(2) == 6
