"""The sweep of docs/python.md on a local two-CPU Ray cluster (when `ray` is installed): the
results equal the serial ones."""

import pytest

import ikseed
from conftest import SCENARIOS

ray = pytest.importorskip("ray", reason="ray is not installed: pip install ray")


def test_a_ray_sweep_equals_the_serial_sweep(cache_dir):
    def one_run(scenario, ga_seed, eval_seed, cache_dir):
        sc = ikseed.Scenario.load(scenario)
        seeds = ikseed.generate_seeds(sc, rng_seed=ga_seed, generations=25, threads=1, cache_dir=cache_dir)
        tables = ikseed.evaluate(sc, seeds, trials=25, rng_seed=eval_seed, baselines=["mid"], mode="local",
                                 threads=1, cache_dir=cache_dir)
        return {"scenario": sc.name, "ga_seed": ga_seed, "eval_seed": eval_seed, "seeds": seeds, "tables": tables}

    grid = [(str(SCENARIOS / s), g, e) for s in ["front-grasp.toml", "can-front.toml"] for g in (1, 2) for e in (1, 2)]
    serial = [one_run(*p, str(cache_dir)) for p in grid]  # also builds the maps the workers read
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(num_cpus=1)(one_run)
        parallel = ray.get([remote.remote(*p, str(cache_dir)) for p in grid])
    finally:
        ray.shutdown()
    assert parallel == serial
    assert all(r["seeds"].fitness > 0 for r in serial)
