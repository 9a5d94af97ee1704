"""Peer benchmark for ikseed-collision: Pinocchio 4.1 + coal on example-robot-data's Panda.

Run in the peers' venv, from anywhere, one benchmark at a time on an otherwise idle machine:

    PEERS_OUT=/tmp/peers/out /tmp/peers/venv/bin/python crates/ikseed-collision/peers/pinocchio_collision.py

Model: example-robot-data 6.0.0 `panda.urdf` with its collision STL meshes and `panda.srdf`
(the same files `cargo bench -p ikseed-benches --bench collision` uses). Collision pairs:
`addAllCollisionPairs` minus the SRDF's `<disable_collisions>`. States: 1000 uniform random
configurations inside the limits (numpy default_rng(7)), arm and finger joints (the second
finger mimics the first). Two variants:
coal's default triangle meshes (BVH of OBB/RSS) and convex hulls of them (`buildConvexHull`,
what ikseed-collision checks). Times are per Python call of `computeCollisions` (stop at the first
collision) and `computeDistances` (every pair), best of 3 passes, binding overhead included
(about 0.2 us for a trivial binding call on this machine, PEERS.md).

It also writes the states and coal's answers to $PEERS_OUT/panda_collision_{states,coal}.csv, so
that `ikseed collide check` can be compared on exactly the same states.
"""
import os
import sysconfig
import time

import numpy as np
import pinocchio as pin

OUT = os.environ.get("PEERS_OUT", "/tmp/peers/out")
SHARE = os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix", "share")
DESC = os.path.join(SHARE, "example-robot-data", "robots", "panda_description")
URDF = os.path.join(DESC, "urdf", "panda.urdf")
SRDF = os.path.join(DESC, "srdf", "panda.srdf")


def load(convex):
    model = pin.buildModelFromUrdf(URDF)
    geom = pin.buildGeomFromUrdf(model, URDF, pin.COLLISION, package_dirs=[SHARE])
    if convex:
        for go in geom.geometryObjects:
            g = go.geometry
            if hasattr(g, "buildConvexHull"):
                g.buildConvexHull(True, "Qt")
                go.geometry = g.convex
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, SRDF)
    return model, geom


def states(model, n, seed):
    """Uniform states; panda_finger_joint2 copies panda_finger_joint1, as the URDF's <mimic> says
    (Pinocchio loads it as an independent joint)."""
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    f1, f2 = (model.idx_qs[model.getJointId(n)] for n in ("panda_finger_joint1", "panda_finger_joint2"))
    out = []
    for _ in range(n):
        q = lo + (hi - lo) * rng.random(model.nq)
        q[f2] = q[f1]
        out.append(q)
    return out


def best_of(fn, qs, passes=3):
    best = float("inf")
    for _ in range(passes):
        t = time.perf_counter()
        for q in qs:
            fn(q)
        best = min(best, (time.perf_counter() - t) / len(qs))
    return best


def main():
    os.makedirs(OUT, exist_ok=True)
    model, _ = load(False)
    qs = states(model, 1000, 7)
    # The CSV names the variables of the URDF (the mimic finger is not one).
    names = [model.names[i] for i in range(1, model.njoints) if model.names[i] != "panda_finger_joint2"]
    cols = [model.idx_qs[model.getJointId(n)] for n in names]
    with open(os.path.join(OUT, "panda_collision_states.csv"), "w") as f:
        f.write(",".join(names) + "\n")
        for q in qs:
            f.write(",".join(repr(float(q[c])) for c in cols) + "\n")
    answers = {}
    for convex in (False, True):
        label = "convex hulls" if convex else "triangle meshes (BVH)"
        model, geom = load(convex)
        data, gdata = model.createData(), geom.createData()

        def collide(q):
            return pin.computeCollisions(model, data, geom, gdata, q, True)

        def distances(q):
            pin.computeDistances(model, data, geom, gdata, q)

        flags = [bool(pin.computeCollisions(model, data, geom, gdata, q, False)) for q in qs]
        free = [q for q, c in zip(qs, flags) if not c]
        mind = []
        for q in qs:
            pin.computeDistances(model, data, geom, gdata, q)
            mind.append(min(r.min_distance for r in gdata.distanceResults))
        answers[convex] = (flags, mind)
        print(f"coal {label}: {len(geom.collisionPairs)} pairs, {100.0 * len(free) / len(qs):.0f}% of 1000 states free")
        print(f"  computeCollisions (stop at first) mixed: {best_of(collide, qs) * 1e9:8.0f} ns")
        print(f"  computeCollisions (stop at first) free:  {best_of(collide, free) * 1e9:8.0f} ns")
        print(f"  computeDistances mixed:                  {best_of(distances, qs) * 1e9:8.0f} ns")
        print(f"  computeDistances free:                   {best_of(distances, free) * 1e9:8.0f} ns")
    with open(os.path.join(OUT, "panda_collision_coal.csv"), "w") as f:
        f.write("row,collision_mesh,min_distance_mesh,collision_convex,min_distance_convex\n")
        for i in range(len(qs)):
            f.write(f"{i + 1},{int(answers[False][0][i])},{answers[False][1][i]!r},"
                    f"{int(answers[True][0][i])},{answers[True][1][i]!r}\n")


if __name__ == "__main__":
    main()
