"""Model: loading, variables and limits, FK and Jacobians against the CLI and finite
differences, and the errors of bad input."""

import numpy as np
import pytest

import ikseed
from conftest import PANDA, SEEDNOID, quat_to_matrix, random_configs, read_csv, run_cli, write_csv

PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def test_panda_variables_and_limits(panda):
    assert panda.name == "panda"
    assert panda.variables == PANDA_JOINTS
    assert panda.num_variables == 7
    assert panda.limits.shape == (7, 2)
    assert np.all(panda.limits[:, 0] < panda.limits[:, 1])
    assert panda.root == "panda_link0"
    assert "panda_link8" in panda.links
    assert panda.path.name == "panda.urdf"
    mid = panda.mid_configuration()
    assert np.allclose(mid, panda.limits.mean(axis=1))
    assert len(panda.fingerprint) == 16


def test_fk_equals_the_cli(panda, cli, tmp_path):
    qs = random_configs(panda, 20, seed=1)
    joints = tmp_path / "joints.csv"
    write_csv(joints, panda.variables, qs)
    header, rows = read_csv(run_cli(cli, "fk", "--robot", PANDA, "--links", "panda_link8,panda_link4", "--joints", joints))
    assert header[:7] == [f"panda_link8_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    for q, row in zip(qs, rows):
        for k, link in enumerate(["panda_link8", "panda_link4"]):
            v = [float(x) for x in row[7 * k: 7 * k + 7]]
            m = panda.fk(q, link)
            assert m.shape == (4, 4) and m.dtype == np.float64
            assert list(m[:3, 3]) == v[:3], "the same chain walk: the same bits"
            assert np.allclose(m[:3, :3], quat_to_matrix(*v[3:]), atol=1e-15)
            assert list(m[3]) == [0, 0, 0, 1]


def test_fk_many_fk_all_and_named_configurations(panda):
    qs = random_configs(panda, 50, seed=2)
    many = panda.fk_many(qs, "panda_link8")
    assert many.shape == (50, 4, 4)
    for q, m in zip(qs, many):
        assert np.array_equal(m, panda.fk(q, "panda_link8"))
    # Lists, other dtypes and strided views are converted.
    assert np.array_equal(panda.fk(list(qs[0]), "panda_link8"), many[0])
    assert np.array_equal(panda.fk_many(np.asfortranarray(qs), "panda_link8"), many)
    assert np.array_equal(panda.fk_many(np.repeat(qs, 2, axis=0)[::2], "panda_link8"), many)
    poses = panda.fk_all(qs[3])
    assert set(poses) == set(panda.links)
    assert np.allclose(poses["panda_link8"], many[3], atol=1e-15)  # the whole tree, walked otherwise
    named = dict(zip(panda.variables, qs[4]))
    assert np.array_equal(panda.fk(named, "panda_link8"), many[4])
    assert np.array_equal(panda.configuration(named), qs[4])
    partial = panda.configuration({"panda_joint2": 0.5}, base=panda.mid_configuration())
    assert partial[1] == 0.5 and partial[0] == panda.mid_configuration()[0]


def test_jacobian_against_finite_differences_and_frames(panda):
    for q in random_configs(panda, 10, seed=3):
        J = panda.jacobian(q, "panda_link8")
        assert J.shape == (6, 7)
        h = 1e-7
        T0 = panda.fk(q, "panda_link8")
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = h
            T1 = panda.fk(q + dq, "panda_link8")
            assert np.allclose((T1[:3, 3] - T0[:3, 3]) / h, J[:3, j], atol=1e-6)
            dR = T1[:3, :3] @ T0[:3, :3].T
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2 * h)
            assert np.allclose(w, J[3:, j], atol=1e-6)
        R = T0[:3, :3]
        local = panda.jacobian(q, "panda_link8", frame="local")
        assert np.allclose(local[:3], R.T @ J[:3], atol=1e-14)
        assert np.allclose(local[3:], R.T @ J[3:], atol=1e-14)
        assert np.array_equal(panda.jacobian(q, "panda_link8", base="panda_link0"), J)
        # Relative to link 2, in its axes and in the world's.
        rel = panda.jacobian(q, "panda_link8", base="panda_link2", frame="base")
        R2 = panda.fk(q, "panda_link2")[:3, :3]
        world = panda.jacobian(q, "panda_link8", base="panda_link2", frame="world")
        assert np.allclose(world[:3], R2 @ rel[:3], atol=1e-14)
        assert np.all(rel[:, :2] == 0), "joints 1 and 2 do not move the tip relative to link 2"


def test_virtual_base_and_mimics(seednoid):
    planar = ikseed.Model.from_urdf(SEEDNOID)
    assert "base_x_joint" in planar.variables  # the bundled Seednoid has its base in the URDF
    panda_base = ikseed.Model.from_urdf(PANDA, virtual_base="planar", virtual_base_origin=(0.0, 0.0, 0.5))
    assert panda_base.variables[:3] == ["base_x_joint", "base_y_joint", "base_theta_joint"]
    assert panda_base.root == "world"
    q = panda_base.zero_configuration()
    q[0] = 1.0
    assert np.allclose(panda_base.fk(q, "panda_link0")[:3, 3], [1.0, 0.0, 0.5])
    # Mimic joints are credited to their source: the Seednoid's lifter knee follows the ankle.
    assert "ankle_joint" in seednoid.variables and "ankle_joint_mimic" not in seednoid.variables
    assert "ankle_joint_mimic" in seednoid.joints
    q = seednoid.mid_configuration()
    J = seednoid.jacobian(q, "body_link")
    assert J.shape == (6, seednoid.num_variables)
    a = seednoid.variables.index("ankle_joint")
    h = 1e-7
    dq = np.zeros_like(q)
    dq[a] = h
    dp = (seednoid.fk(q + dq, "body_link")[:3, 3] - seednoid.fk(q, "body_link")[:3, 3]) / h
    assert np.allclose(dp, J[:3, a], atol=1e-6), "the ankle's column includes its mimic's motion"


def test_bad_input_names_the_argument(panda, tmp_path):
    with pytest.raises(ValueError, match=r"q: expected an array of shape \(7,\)"):
        panda.fk(np.zeros(6), "panda_link8")
    with pytest.raises(ValueError, match=r"Q: expected an array of shape \(n, 7\)"):
        panda.fk_many(np.zeros((3, 6)), "panda_link8")
    with pytest.raises(TypeError, match="q: not an array of numbers"):
        panda.fk(["a"] * 7, "panda_link8")
    with pytest.raises(ikseed.UrdfError, match="link: unknown link 'nope'"):
        panda.fk(np.zeros(7), "nope")
    with pytest.raises(ikseed.UrdfError, match="'hand_joint' is not a variable"):
        panda.fk({"hand_joint": 1.0}, "panda_link8")
    with pytest.raises(ValueError, match="frame: 'tool' is not"):
        panda.jacobian(np.zeros(7), "panda_link8", frame="tool")
    with pytest.raises(ikseed.UrdfError, match="is not below"):
        panda.jacobian(np.zeros(7), "panda_link2", base="panda_link5")
    with pytest.raises(ikseed.UrdfError, match="missing.urdf"):
        ikseed.Model.from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(ikseed.UrdfError, match="duplicate link name 'a'"):
        ikseed.Model.from_urdf_string('<robot name="r"><link name="a"/><link name="a"/></robot>')
    with pytest.raises(ValueError, match="virtual_base: 'wheels'"):
        ikseed.Model.from_urdf(PANDA, virtual_base="wheels")
    assert issubclass(ikseed.UrdfError, ikseed.Error)
