"""ReachMap: build and open a map, query it, equal to `ikseed map query`; errors."""

import numpy as np
import pytest

import ikseed
from conftest import PANDA, ROBOTS, SEEDNOID, matrix_to_xyzquat, read_csv, run_cli


@pytest.fixture(scope="module")
def right_map(seednoid, tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "right.ikmap"
    calls = []
    m = ikseed.ReachMap.build(seednoid, "right", path, step_deg=10.0, threads=2,
                              progress=lambda stage, done, total: calls.append((stage, done, total)))
    assert calls and calls[-1][1] == calls[-1][2]
    return m, path


def test_build_open_and_query_equal_the_cli(seednoid, right_map, cli):
    m, path = right_map
    assert m.arm == "right" and m.base_link == "body_link" and m.hand_link == "r_hand_link"
    assert m.grasp_link == "r_eef_grasp_link"
    assert m.joint_names[0] == "r_shoulder_p_joint" and len(m.joint_names) == 8
    assert m.num_samples > 0 and m.num_cells > 0 and m.file_len == path.stat().st_size
    q = seednoid.mid_configuration()
    hand = np.linalg.inv(seednoid.fk(q, "body_link")) @ seednoid.fk(q, "r_hand_link")
    states = m.query(hand, radius=0.05)
    assert states.shape[1] == 8 and len(states) > 0
    again = ikseed.ReachMap.open(seednoid, path).query(hand, radius=0.05)
    assert np.array_equal(states, again)
    pose = matrix_to_xyzquat(hand)
    header, rows = read_csv(run_cli(cli, "map", "query", path, "--robot", SEEDNOID, "--radius", 0.05,
                                    "--pose", ",".join(repr(float(x)) for x in pose)))
    assert header == m.joint_names
    from7 = m.query(np.array(pose), radius=0.05)
    assert [[float(x) for x in r] for r in rows] == from7.tolist()
    assert len(m.query(hand, radius=0.0)) <= len(states)


def test_bad_input(seednoid, right_map, panda, tmp_path):
    m, path = right_map
    with pytest.raises(ValueError, match="radius must be from 0 to 0.5 m, got -1"):
        m.query(np.eye(4), radius=-1.0)
    with pytest.raises(ValueError, match=r"pose: expected an array of shape \(4, 4\) or \(7,\)"):
        m.query(np.zeros(3))
    with pytest.raises(ValueError, match="frame: 'wrist' is not 'hand' or 'grasp'"):
        m.query(np.eye(4), frame="wrist")
    with pytest.raises(ikseed.ArmError, match="body_link"):
        ikseed.ReachMap.open(panda, path)
    with pytest.raises(ikseed.MapError, match="nothing.ikmap"):
        ikseed.ReachMap.open(seednoid, tmp_path / "nothing.ikmap")
    with pytest.raises(ikseed.ArmError, match="no arm is named 'middle'"):
        ikseed.ReachMap.build(seednoid, "middle", tmp_path / "x.ikmap", step_deg=10.0)
    with pytest.raises(ValueError, match="step_deg must be a positive number"):
        ikseed.ReachMap.build(seednoid, "right", tmp_path / "x.ikmap", step_deg=0.0)
    with pytest.raises(ikseed.ArmError, match="panda.urdf"):
        ikseed.ReachMap.build(panda, "right", tmp_path / "x.ikmap", arms=SEEDNOID.parent / "arms.toml")


DUAL_PANDA = ROBOTS / "dual-panda" / "dual_panda.urdf"


def test_a_pose_map_arm_reaches_the_exact_pose_and_equals_the_cli(tmp_path, cli):
    model = ikseed.Model.from_urdf(DUAL_PANDA)
    path = tmp_path / "right.ikmap"
    m = ikseed.ReachMap.build(model, "right", path, threads=2)
    assert m.completion == "pose-map" and m.pose_angle_deg == pytest.approx(30.0)
    assert m.hand_link == "r_panda_hand" and len(m.joint_names) == 7
    assert m.num_samples == 12 * 7 * 12 * 6 * 12 * 8 * 12, "a pose map's default step: 30 degrees"
    q = model.configuration({"r_panda_joint2": 0.3, "r_panda_joint4": -1.8, "r_panda_joint6": 1.9})
    base = model.fk(q, m.base_link)
    hand = np.linalg.inv(base) @ model.fk(q, m.hand_link)
    states = m.query(hand, radius=0.08)
    assert len(states) > 0
    for row in states:
        got = np.linalg.inv(base) @ model.fk(model.configuration(dict(zip(m.joint_names, row)), q), m.hand_link)
        assert np.abs(got - hand).max() < 1e-4
    # A wider angle completes at least as many samples; the CLI gives the same states.
    wide = ikseed.ReachMap.open(model, path, pose_angle_deg=60.0)
    assert wide.pose_angle_deg == pytest.approx(60.0) and len(wide.query(hand, radius=0.08)) >= len(states)
    header, rows = read_csv(run_cli(cli, "map", "query", path, "--robot", DUAL_PANDA, "--radius", 0.08,
                                    "--pose", ",".join(repr(float(x)) for x in matrix_to_xyzquat(hand))))
    assert header == m.joint_names
    assert np.allclose(np.array([[float(x) for x in r] for r in rows]), m.query(np.array(matrix_to_xyzquat(hand)), radius=0.08))
    with pytest.raises(ValueError, match="pose_angle_deg"):
        ikseed.ReachMap.open(model, path, pose_angle_deg=0.0)


def test_a_spherical_wrist_map_has_no_pose_angle(seednoid, right_map):
    m, path = right_map
    assert m.completion == "spherical-wrist" and m.pose_angle_deg is None
    with pytest.raises(ValueError, match="pose_angle_deg"):
        ikseed.ReachMap.open(seednoid, path, pose_angle_deg=20.0)
