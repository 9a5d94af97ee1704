"""Goodness and the other measures: values, limits, batches equal to single calls, errors."""

import numpy as np
import pytest

import ikseed
from conftest import random_configs


def test_goodness_and_measures(panda):
    q = panda.mid_configuration()
    online = panda.variables
    g = ikseed.goodness(panda, q, "panda_link8", online)
    y = ikseed.manipulability(panda, q, "panda_link8", online, measure="yoshikawa")
    assert g > 0 and y > 0
    # Every joint at least d_max from its limits: the goodness is Yoshikawa's scaled by d_max^6.
    lim = panda.limits
    if np.all(np.minimum(q - lim[:, 0], lim[:, 1] - q) >= 0.25):
        assert g == pytest.approx(y * 0.25 ** 6, rel=1e-12)
    # At a limit the goodness is 0.
    at_limit = q.copy()
    at_limit[3] = lim[3, 1]
    assert ikseed.goodness(panda, at_limit, "panda_link8", online) == 0.0
    for m in ("inverse-condition", "manip1", "manip2", "paper"):
        v = ikseed.manipulability(panda, q, "panda_link8", online, measure=m)
        assert np.isfinite(v) and v >= 0
    e = ikseed.GoodnessEvaluator(panda, ["panda_link8", "panda_link6"], online)
    assert e.measure == "paper" and e.tips == ["panda_link8", "panda_link6"]
    each = e.evaluate_each(q)
    assert each.shape == (2,) and e.evaluate(q) == each.min()
    assert each[0] == g


def test_batches_equal_single_evaluations(panda):
    e = ikseed.GoodnessEvaluator(panda, "panda_link8", panda.variables[:6])
    qs = random_configs(panda, 37, seed=8)
    many = e.evaluate_many(qs)
    assert many.shape == (37,)
    assert [float(x) for x in many] == [e.evaluate(q) for q in qs], "the same bits, four at a time or one"


def test_bad_input(panda):
    q = panda.mid_configuration()
    with pytest.raises(ValueError, match="measure: 'volume' is not one of paper, yoshikawa"):
        ikseed.manipulability(panda, q, "panda_link8", panda.variables, measure="volume")
    with pytest.raises(ikseed.GoodnessError, match="'d_max' must be a positive finite number"):
        ikseed.goodness(panda, q, "panda_link8", panda.variables, d_max=-1)
    with pytest.raises(ikseed.UrdfError, match="online: 'elbow' is not a variable"):
        ikseed.goodness(panda, q, "panda_link8", ["elbow"])
    with pytest.raises(ikseed.UrdfError, match="tips: unknown link 'tool'"):
        ikseed.goodness(panda, q, "tool", panda.variables)
    bad = q.copy()
    bad[0] = np.inf
    with pytest.raises(ikseed.GoodnessError, match="'panda_joint1' is not finite"):
        ikseed.goodness(panda, bad, "panda_link8", panda.variables)
