"""ikseed's Python API beside the peers' own Python bindings, in one run, on the peers' problem:
the Panda of example-robot-data, base panda_link0, tip panda_link8, the 1000 targets of
`make_targets.py` (`$PEERS_OUT/targets.csv`) with their random seeds.

- FK and Jacobian per call: `Model.fk` / `Model.jacobian` against Pinocchio's
  `forwardKinematics` + `updateFramePlacement` (with and without `.homogeneous`, the 4x4 numpy
  array ikseed returns) and `computeFrameJacobian` (LOCAL_WORLD_ALIGNED; LOCAL), 1000 random
  in-limit configurations cycled, best of 3 loops (the protocol of `bench_pinocchio.py`).
- IK per call: `IkSolver.solve` against pytracik (Speed, 5 ms) and the Robotics Toolbox's
  `ik_LM` (tol 5e-11), random seeds, every answer checked by the peers' `common.Verifier`
  (Pinocchio FK, in limits, max |error| <= 1e-5); `IkSolver.solve_many` over the 1000 targets.

Run it with the peers' venv Python after installing the ikseed wheel into it:
    $PEERS_ROOT/venv/bin/python crates/ikseed-py/bench/bench_python.py [calls=100000]
It prints a markdown table: call, ikseed us, peer, peer us, ratio, success.
"""

import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
PEERS = Path(os.environ.get("PEERS_DIR", REPO.parent / "shared" / "bench" / "peers"))
sys.path.insert(0, str(PEERS))

import common  # noqa: E402  (the peers' shared setup: URDF, Pinocchio model, targets, verifier)
import ikseed  # noqa: E402

CALLS = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000


def loop_ns(fn, qs):
    """One loop of CALLS calls cycling through qs, in ns per call."""
    n = len(qs)
    t0 = time.perf_counter_ns()
    for i in range(CALLS):
        fn(qs[i % n])
    return (time.perf_counter_ns() - t0) / CALLS


def compare(ours, qs_ours, theirs, qs_theirs, rounds=3):
    """The best of `rounds` loops of each, the two alternating (so that both see the same host)."""
    ours(qs_ours[0]), theirs(qs_theirs[0])
    a = b = float("inf")
    for _ in range(rounds):
        a = min(a, loop_ns(ours, qs_ours))
        b = min(b, loop_ns(theirs, qs_theirs))
    return a, b


def main():
    import pinocchio as pin

    urdf = common.panda_urdf()
    model = ikseed.Model.from_urdf(urdf)
    pm, data, fid = common.pin_arm()
    arm = [model.variables.index(j) for j in common.ARM_JOINTS]
    rng = np.random.default_rng(0)
    q7 = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit, size=(1000, 7))
    qs_pin = [np.ascontiguousarray(q) for q in q7]
    full = np.zeros((1000, model.num_variables))
    full[:, arm] = q7
    qs_ik = [np.ascontiguousarray(q) for q in full]
    tip = common.TIP

    # The two agree before anything is timed.
    for qp, qi in zip(qs_pin[:100], qs_ik[:100]):
        pin.forwardKinematics(pm, data, qp)
        M = pin.updateFramePlacement(pm, data, fid).homogeneous
        assert np.max(np.abs(model.fk(qi, tip) - M)) < 1e-9
        J = pin.computeFrameJacobian(pm, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.max(np.abs(model.jacobian(qi, tip)[:, arm] - J)) < 1e-9

    def pin_fk(q):
        pin.forwardKinematics(pm, data, q)
        return pin.updateFramePlacement(pm, data, fid)

    def pin_fk_numpy(q):
        pin.forwardKinematics(pm, data, q)
        return pin.updateFramePlacement(pm, data, fid).homogeneous

    rows = []
    fk = lambda q: model.fk(q, tip)  # noqa: E731
    a, b = compare(fk, qs_ik, pin_fk_numpy, qs_pin)
    rows.append(("fk, 4x4 numpy", a, "pin fk + updateFramePlacement, .homogeneous (4x4 numpy)", b, ""))
    a, b = compare(fk, qs_ik, pin_fk, qs_pin)
    rows.append(("fk, 4x4 numpy", a, "pin fk + updateFramePlacement (an SE3, no numpy)", b, ""))
    # Positional arguments, as Pinocchio's calls take them (a keyword costs about 0.2 us more in
    # the stable ABI of Python 3.9, which parses keywords from a dict).
    a, b = compare(lambda q: model.jacobian(q, tip), qs_ik,
                   lambda q: pin.computeFrameJacobian(pm, data, q, fid, pin.LOCAL_WORLD_ALIGNED), qs_pin)
    rows.append(("jacobian, world frame", a, "pin computeFrameJacobian LOCAL_WORLD_ALIGNED", b, ""))
    a, b = compare(lambda q: model.jacobian(q, tip, None, "local"), qs_ik,
                   lambda q: pin.computeFrameJacobian(pm, data, q, fid, pin.LOCAL), qs_pin)
    rows.append(("jacobian, local frame", a, "pin computeFrameJacobian LOCAL", b, ""))
    a, b = compare(lambda q: model.jacobian(q, tip, frame="local"), qs_ik,
                   lambda q: pin.computeFrameJacobian(pm, data, q, fid, pin.LOCAL), qs_pin)
    rows.append(("jacobian, local frame, as a keyword (frame=)", a, "pin computeFrameJacobian LOCAL", b, ""))

    # IK on the peers' targets and random seeds.
    T = common.load_targets()
    n = len(T["pos"])
    verifier = common.Verifier()
    poses = np.zeros((n, 4, 4))
    for i in range(n):
        poses[i, :3, :3] = common.quat_xyzw_to_R(T["quat_xyzw"][i])
        poses[i, :3, 3] = T["pos"][i]
        poses[i, 3, 3] = 1.0
    seeds = np.zeros((n, model.num_variables))
    seeds[:, arm] = T["seed_rand"]
    solver = ikseed.IkSolver(model, common.BASE, tip, active=common.ARM_JOINTS)

    def ik_row(solve):
        times, ok = [], []
        for i in range(n):
            t0 = time.perf_counter()
            q = solve(i)
            times.append(time.perf_counter() - t0)
            ok.append(verifier.ok(q, T["pos"][i], T["quat_xyzw"][i])[0])
        return 1e6 * float(np.mean(times)), 100.0 * float(np.mean(ok))

    def ikseed_solve(i):
        r = solver.solve(poses[i], seeds[i])
        return r.q[arm] if r.converged else None

    ik_us, ik_ok = ik_row(ikseed_solve)
    peers = []
    try:
        import pytracik

        tracik = pytracik.TRAC_IK(common.BASE, tip, open(urdf).read(), 0.005, 1e-5, pytracik.SolveType.Speed)
        lo, hi = common.limits()
        pytracik.set_joint_limits(tracik, list(lo), list(hi))  # pytracik 0.0.3 reads the soft limits as 0

        def tracik_solve(i):
            p, (x, y, z, w) = T["pos"][i], T["quat_xyzw"][i]
            r = pytracik.ik(tracik, T["seed_rand"][i], p[0], p[1], p[2], x, y, z, w)
            return r[1:] if r[0] > 0 else None

        peers.append(("TRAC-IK (pytracik) Speed 5 ms", *ik_row(tracik_solve)))
    except ImportError as e:
        print(f"pytracik not run: {e}", file=sys.stderr)
    try:
        import roboticstoolbox as rtb
        import xacrodoc.packages as xp

        warnings.filterwarnings("ignore")
        share = Path(urdf).parents[3]
        xp.update_package_cache({"example-robot-data": str(share)})
        ets = rtb.Robot.URDF(urdf).ets(start=common.BASE, end=tip)

        def rtb_solve(i):
            sol = ets.ik_LM(poses[i], q0=T["seed_rand"][i], tol=5e-11)
            return sol.q if sol.success else None

        peers.append(("Robotics Toolbox ik_LM tol 5e-11", *ik_row(rtb_solve)))
    except ImportError as e:
        print(f"roboticstoolbox not run: {e}", file=sys.stderr)
    for name, us, ok in peers:
        rows.append(("IkSolver.solve, random seeds", 1000 * ik_us, name, 1000 * us, f"{ik_ok:.1f}% vs {ok:.1f}%"))

    t0 = time.perf_counter()
    batch = solver.solve_many(poses, seeds)
    wall = time.perf_counter() - t0
    ok = [verifier.ok(batch["q"][i][arm] if batch["converged"][i] else None, T["pos"][i], T["quat_xyzw"][i])[0]
          for i in range(n)]
    rows.append((f"IkSolver.solve_many, {n} targets, all cores (per target)", 1e9 * wall / n, "", None,
                 f"{100.0 * np.mean(ok):.1f}%"))

    print(f"ikseed {ikseed.__version__} (Python), pinocchio {pin.__version__}, {os.cpu_count()} cores, "
          f"calls={CALLS}, best of 3; IK: {n} targets of {common.TARGETS_CSV}")
    print("| call | ikseed us | peer | peer us | ratio | success |")
    print("|---|---|---|---|---|---|")
    for call, ours, peer, theirs, success in rows:
        ratio = f"{ours / theirs:.2f}" if theirs else ""
        peer_us = f"{theirs / 1000:.3f}" if theirs else ""
        print(f"| {call} | {ours / 1000:.3f} | {peer} | {peer_us} | {ratio} | {success} |")


if __name__ == "__main__":
    main()
