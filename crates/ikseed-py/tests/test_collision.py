"""CollisionChecker: equal to `ikseed collide check`, batches equal to single checks, an
environment from dicts, errors."""

import numpy as np
import pytest

import ikseed
from conftest import SEEDNOID, random_configs, read_csv, run_cli, write_csv


def test_checks_equal_the_cli(seednoid, cli, tmp_path):
    checker = ikseed.CollisionChecker(seednoid)
    qs = random_configs(seednoid, 40, seed=21)
    qs[0] = seednoid.mid_configuration()
    joints = tmp_path / "joints.csv"
    write_csv(joints, seednoid.variables, qs)
    header, rows = read_csv(run_cli(cli, "collide", "check", "--robot", SEEDNOID, "--joints", joints, "--quiet"))
    c = {h: i for i, h in enumerate(header)}
    hits = checker.check_many(qs, threads=2)
    assert hits.dtype == np.bool_ and hits.shape == (40,)
    for q, row, hit in zip(qs, rows, hits):
        assert checker.check(q) == (row[c["collision"]] == "1") == hit
        pairs = [tuple(p.split(":")) for p in row[c["pairs"]].split(";") if p]
        assert checker.colliding_pairs(q) == pairs
        d = checker.distance(q)
        assert d["distance"] == float(row[c["min_distance"]])
        assert d["pair"] == (row[c["closest_first"]], row[c["closest_second"]])
    assert np.array_equal(checker.check_many(qs, threads=1), hits)
    assert len(checker.checked_pairs) > 0 and checker.objects == [] and checker.margin == 0.0


def test_environment_objects_from_dicts(seednoid):
    q = seednoid.mid_configuration()
    hand = seednoid.fk(q, "r_hand_link")[:3, 3]
    box = {"name": "table", "shape": "box", "size": [0.2, 0.2, 0.2], "xyz": list(hand)}
    checker = ikseed.CollisionChecker(seednoid, env=[box])
    assert checker.objects == ["table"]
    assert checker.check(q)
    assert any("table" in p for p in checker.colliding_pairs(q))
    far = dict(box, xyz=[5.0, 5.0, 5.0])
    assert ikseed.CollisionChecker(seednoid, env=[far]).check(q) == ikseed.CollisionChecker(seednoid).check(q)


def test_bad_input(seednoid, tmp_path):
    with pytest.raises(ValueError, match="margin must be a distance of 0 m or more"):
        ikseed.CollisionChecker(seednoid, margin=-0.1)
    with pytest.raises(ikseed.CollisionError, match="missing.srdf"):
        ikseed.CollisionChecker(seednoid, srdf=tmp_path / "missing.srdf")
    with pytest.raises(ikseed.CollisionError, match="shape"):
        ikseed.CollisionChecker(seednoid, env=[{"name": "x", "shape": "blob"}])
    checker = ikseed.CollisionChecker(seednoid)
    with pytest.raises(ValueError, match=r"Q: expected an array of shape \(n, "):
        checker.check_many(np.zeros(3))
