"""FK and Jacobians against Pinocchio to 1e-9, when `pin` is installed (CI installs it)."""

import os
from pathlib import Path

import numpy as np
import pytest

import ikseed
from conftest import PANDA, random_configs

pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is not installed: pip install pin")


def robots():
    yield "panda", PANDA, "panda_link8"
    erd = os.environ.get("IKSEED_EXAMPLE_ROBOT_DATA")
    if erd:
        ur5 = Path(erd) / "ur_description" / "urdf" / "ur5_robot.urdf"
        if ur5.is_file():
            yield "ur5", ur5, "tool0"


@pytest.mark.parametrize("name,urdf,tip", list(robots()), ids=[r[0] for r in robots()])
def test_fk_and_jacobians_agree_with_pinocchio(name, urdf, tip):
    model = ikseed.Model.from_urdf(urdf)
    pm = pin.buildModelFromUrdf(str(urdf))
    data = pm.createData()
    fid = pm.getFrameId(tip)
    # Pinocchio's joint order and ours, by joint name (continuous joints: cos/sin in Pinocchio).
    cols = [model.variables.index(pm.names[j]) for j in range(1, pm.njoints)]
    for q in random_configs(model, 200, seed=5):
        qp = np.zeros(pm.nq)
        for j in range(1, pm.njoints):
            x = q[cols[j - 1]]
            i = pm.idx_qs[j]
            if pm.nqs[j] == 2:
                qp[i], qp[i + 1] = np.cos(x), np.sin(x)
            else:
                qp[i] = x
        pin.forwardKinematics(pm, data, qp)
        M = pin.updateFramePlacement(pm, data, fid).homogeneous
        assert np.max(np.abs(model.fk(q, tip) - M)) < 1e-9
        for frame, ref in (("world", pin.LOCAL_WORLD_ALIGNED), ("local", pin.LOCAL)):
            Jp = pin.computeFrameJacobian(pm, data, qp, fid, ref)
            J = model.jacobian(q, tip, frame=frame)
            Jp_ours = np.zeros_like(J)
            for j in range(1, pm.njoints):
                Jp_ours[:, cols[j - 1]] = Jp[:, pm.idx_vs[j]]
            assert np.max(np.abs(J - Jp_ours)) < 1e-9, frame
