"""IkSolver: single solves and batches, equal to `ikseed ik batch`, independent of the thread
count, and the errors of bad input."""

import numpy as np
import pytest

import ikseed
from conftest import PANDA, SEEDNOID, matrix_to_xyzquat, random_configs, read_csv, run_cli, write_csv


@pytest.fixture(scope="module")
def problem(panda):
    truth = random_configs(panda, 200, seed=11)
    targets = panda.fk_many(truth, "panda_link8")
    solver = ikseed.IkSolver(panda, "panda_link0", "panda_link8")
    seeds = solver.random_seeds(len(truth), rng_seed=3)
    return solver, targets, seeds


def test_single_solves_converge_inside_the_limits(panda, problem):
    solver, targets, seeds = problem
    assert solver.active == panda.variables and solver.tips == ["panda_link8"] and solver.base == "panda_link0"
    lim = panda.limits
    for T, s in zip(targets[:50], seeds[:50]):
        r = solver.solve(T, s)
        assert r and r.converged and r.status == "converged"
        assert r.position_error <= 1e-5 and r.rotation_error <= 1e-5
        assert np.all(r.q >= lim[:, 0]) and np.all(r.q <= lim[:, 1])
        assert np.max(np.abs(panda.fk(r.q, "panda_link8")[:3, 3] - T[:3, 3])) <= 1e-5
        assert set(r.joints) == set(panda.variables) and r.joints["panda_joint1"] == r.q[0]
    # The same target as x, y, z, qx, qy, qz, qw gives the same solve.
    r7 = solver.solve(np.array(matrix_to_xyzquat(targets[0])), seeds[0])
    assert r7.converged
    # A position target leaves the orientation free.
    rp = solver.solve(targets[1][:3, 3], seeds[1])
    assert rp.converged and rp.rotation_error == 0.0


def test_batches_equal_the_cli_and_any_thread_count(panda, problem, cli, tmp_path):
    solver, targets, seeds = problem
    one = solver.solve_many(targets, seeds, threads=1)
    two = solver.solve_many(targets, seeds, threads=2)
    assert np.array_equal(one["q"], two["q"]) and one["status"] == two["status"]
    assert one["q"].shape == (200, 7) and one["converged"].dtype == np.bool_
    assert one["converged"].mean() >= 0.999
    csv = tmp_path / "targets.csv"
    header = ["px", "py", "pz", "qx", "qy", "qz", "qw"] + panda.variables
    write_csv(csv, header, [matrix_to_xyzquat(T) + list(s) for T, s in zip(targets, seeds)])
    out = tmp_path / "results.csv"
    run_cli(cli, "ik", "batch", "--robot", PANDA, "--base", "panda_link0", "--tip", "panda_link8",
            "--targets", csv, "--seed", "csv", "--quiet", "--out", out)
    h, rows = read_csv(out.read_text())
    cols = [h.index(j) for j in panda.variables]
    # The CLI reads the targets as x, y, z and a quaternion: solve those same values here.
    poses = np.array([matrix_to_xyzquat(T) for T in targets])
    ours = solver.solve_many(poses, seeds)
    for i, r in enumerate(rows):
        assert r[h.index("status")] == ours["status"][i]
        assert [float(r[c]) for c in cols] == list(ours["q"][i]), f"row {i}"


def test_two_tips_and_an_active_subset(seednoid):
    arm = ["r_shoulder_p_joint", "r_shoulder_r_joint", "r_shoulder_y_joint", "r_elbow_joint",
           "r_wrist_y_joint", "r_wrist_p_joint", "r_wrist_r_joint", "r_hand_y_joint"]
    left = [j.replace("r_", "l_", 1) for j in arm]
    solver = ikseed.IkSolver(seednoid, "body_link", ["r_hand_link", "l_hand_link"], active=arm + left)
    q0 = seednoid.mid_configuration()
    truth = random_configs(seednoid, 5, seed=4)
    for t in truth:
        q = q0.copy()
        for j in arm + left:
            k = seednoid.variables.index(j)
            q[k] = t[k]
        body = np.linalg.inv(seednoid.fk(q, "body_link"))
        targets = np.stack([body @ seednoid.fk(q, "r_hand_link"), body @ seednoid.fk(q, "l_hand_link")])
        r = solver.solve(targets, q0)
        # Joints outside the active set stay at the seed's values, to the bit.
        fixed = [i for i, n in enumerate(seednoid.variables) if n not in arm + left]
        assert np.array_equal(r.q[fixed], q0[fixed])
        if r.converged:
            assert r.position_error <= 1e-5
        r2 = solver.solve(list(targets), q0)
        assert np.array_equal(r.q, r2.q)
    many = solver.solve_many(np.stack([targets, targets]), q0)
    assert many["q"].shape == (2, seednoid.num_variables)


def test_bad_input_names_the_argument(panda, problem):
    solver, targets, seeds = problem
    with pytest.raises(ValueError, match=r"target: expected an array of shape \(4, 4\), \(7,\) or \(3,\), got shape \(4,\)"):
        solver.solve(np.zeros(4), seeds[0])
    with pytest.raises(ValueError, match=r"targets: expected an array of shape \(n, 4, 4\)"):
        solver.solve_many(np.zeros((3, 5)), seeds[0])
    with pytest.raises(ValueError, match=r"seeds: expected an array of shape \(7,\).*or \(n, 7\) with n = 200"):
        solver.solve_many(targets, np.zeros((3, 7)))
    with pytest.raises(ValueError, match=r"seed: expected an array of shape \(7,\)"):
        solver.solve(targets[0], np.zeros(8))
    bad = seeds[0].copy()
    bad[2] = np.nan
    with pytest.raises(ikseed.IkError, match="'panda_joint3' is not finite"):
        solver.solve(targets[0], bad)
    skew = targets[0].copy()
    skew[:3, :3] *= 2
    with pytest.raises(ikseed.IkError, match="target of tip 0 \\('panda_link8'\\)"):
        solver.solve(skew, seeds[0])
    many = np.stack([targets[0], skew])
    with pytest.raises(ikseed.IkError, match=r"targets\[1\]: the target of tip 0"):
        solver.solve_many(many, seeds[0])
    with pytest.raises(ValueError, match=r"target: the last row of a 4x4 pose"):
        solver.solve(np.ones((4, 4)), seeds[0])
    with pytest.raises(ikseed.UrdfError, match="base/tips: unknown link 'hand'"):
        ikseed.IkSolver(panda, "panda_link0", "hand")
    with pytest.raises(ikseed.UrdfError, match="active: 'finger' is not a variable"):
        ikseed.IkSolver(panda, "panda_link0", "panda_link8", active=["finger"])
    with pytest.raises(ikseed.IkError, match="'position_tolerance' must be a positive"):
        ikseed.IkSolver(panda, "panda_link0", "panda_link8", tol=-1)
    with pytest.raises(ValueError, match="threads must be from 1 to 1024, got 0"):
        solver.solve_many(targets, seeds, threads=0)
