"""Shared fixtures: the repository's bundled robots and scenarios, a map cache shared by the
Python API and the command line, and the `ikseed` CLI the results are compared with."""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import ikseed

REPO = Path(__file__).resolve().parents[3]
ROBOTS = REPO / "data" / "robots"
SCENARIOS = REPO / "data" / "scenarios"
PANDA = ROBOTS / "panda" / "panda.urdf"
SEEDNOID = ROBOTS / "seednoid" / "seednoid.urdf"


@pytest.fixture(scope="session")
def panda():
    return ikseed.Model.from_urdf(PANDA)


@pytest.fixture(scope="session")
def seednoid():
    return ikseed.Model.from_urdf(SEEDNOID)


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    """The map and collision-matrix cache shared by every test of the run (maps are built on first use)."""
    return tmp_path_factory.mktemp("ikseed-cache")


@pytest.fixture(scope="session")
def cli():
    """The `ikseed` command line: $IKSEED_CLI, else target/release/ikseed, else target/debug/ikseed."""
    candidates = [os.environ.get("IKSEED_CLI"), REPO / "target" / "release" / "ikseed", REPO / "target" / "debug" / "ikseed"]
    for c in candidates:
        if c and Path(c).is_file():
            return str(c)
    pytest.skip("the ikseed CLI is not built (cargo build --release -p ikseed-cli, or set IKSEED_CLI)")


def run_cli(cli, *args, cwd=REPO):
    """Runs the CLI; returns its standard output (fails the test with its standard error)."""
    r = subprocess.run([cli, *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert r.returncode == 0, f"ikseed {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}"
    return r.stdout


def write_csv(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for row in rows:
            f.write(",".join(repr(float(x)) for x in row) + "\n")


def read_csv(text):
    lines = [l for l in text.splitlines() if l and not l.startswith("#")]
    header = lines[0].split(",")
    return header, [l.split(",") for l in lines[1:]]


def random_configs(model, n, seed=0):
    """n random configurations inside the limits (unbounded joints in [-pi, pi])."""
    lim = model.limits.copy()
    lim[~np.isfinite(lim[:, 0]), 0] = -np.pi
    lim[~np.isfinite(lim[:, 1]), 1] = np.pi
    rng = np.random.default_rng(seed)
    return rng.uniform(lim[:, 0], lim[:, 1], size=(n, model.num_variables))


def quat_to_matrix(x, y, z, w):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_xyzquat(m):
    """A 4x4 pose as x, y, z, qx, qy, qz, qw (w >= 0)."""
    r = m[:3, :3]
    t = np.trace(r)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        q = [0.0, 0.0, 0.0]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        w = (r[k, j] - r[j, k]) / s
        x, y, z = q
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return [*m[:3, 3], x, y, z, w]
