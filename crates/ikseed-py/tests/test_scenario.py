"""Scenarios, the seed generator and the evaluation: equal to `ikseed seed` and `ikseed eval`
on the bundled front grasp, scenarios from dicts, progress, interrupts and errors."""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

import ikseed
from conftest import REPO, SCENARIOS, run_cli

FRONT = "data/scenarios/front-grasp.toml"  # relative, as seeds.json records it


@pytest.fixture()
def in_repo(monkeypatch):
    monkeypatch.chdir(REPO)


@pytest.fixture(scope="module")
def cli_seeds(cli, cache_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("seed")
    run_cli(cli, "seed", "--scenario", FRONT, "--out", out, "--map-cache", cache_dir, "--quiet")
    return out / "seeds.json"


def test_scenario_properties():
    sc = ikseed.Scenario.load(SCENARIOS / "front-grasp.toml")
    assert sc.name == "front-grasp" and sc.steps == ["pre-grasp", "grasp"] and sc.seeded_steps == sc.steps
    assert sc.radius == 0.01 and sc.generations == 300 and sc.population == 50 and sc.snapshots == [7, 25, 100]
    assert sc.measure == "paper" and sc.urdf.name == "seednoid.urdf"
    assert sc.with_radius(0.007).radius == 0.007 and sc.radius == 0.01
    with pytest.raises(ikseed.ScenarioError, match="map.radius"):
        sc.with_radius(-1.0)


def test_generate_seeds_equals_the_cli(in_repo, cli_seeds, cache_dir):
    calls = []
    seeds = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir,
                                  progress=lambda g, f: calls.append((g, f)))
    assert seeds.to_json() == cli_seeds.read_text(), "seeds.json, byte for byte"
    assert [g for g, _ in calls] == list(range(len(calls))) and len(calls) == 301
    assert np.array_equal(seeds.history, [f for _, f in calls])
    assert seeds.feasible and seeds.fitness > 0 and seeds.steps == ["pre-grasp", "grasp"]
    assert seeds.array.shape == (2, len(seeds.variables))
    grasp = seeds.state("grasp")
    assert dict(zip(seeds.variables, grasp)) == seeds.states["grasp"]
    assert [s["generation"] for s in seeds.snapshots] == [7, 25, 100]
    assert ikseed.Seeds.load(cli_seeds) == seeds
    # Results do not depend on the thread count.
    one = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, threads=1, generations=40)
    two = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, threads=2, generations=40)
    assert one == two


def test_cmaes_equals_the_cli(in_repo, cli, cache_dir, tmp_path):
    run_cli(cli, "seed", "--scenario", FRONT, "--out", tmp_path, "--map-cache", cache_dir, "--quiet",
            "--optimizer", "cmaes")
    seeds = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, optimizer="cmaes")
    assert seeds.to_json() == (tmp_path / "seeds.json").read_text(), "seeds.json, byte for byte"
    assert json.loads(seeds.to_json())["ga"]["method"] == "cmaes" and seeds.feasible
    with pytest.raises(ValueError, match="nelder"):
        ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, optimizer="nelder")


def test_warm_start_equals_the_cli_and_follows_a_moved_target(in_repo, cli, cache_dir, tmp_path):
    first = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, optimizer="cmaes")
    first.save(tmp_path / "first.json")
    run_cli(cli, "seed", "--scenario", FRONT, "--out", tmp_path / "cli", "--map-cache", cache_dir, "--quiet",
            "--optimizer", "cmaes", "--warm-start", tmp_path / "first.json")
    again = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, optimizer="cmaes",
                                  warm_start=first)
    assert again.to_json() == (tmp_path / "cli" / "seeds.json").read_text(), "seeds.json, byte for byte"
    assert ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, optimizer="cmaes",
                                 warm_start=tmp_path / "first.json") == again
    assert again.fitness >= first.fitness, "the earlier best is never lost"
    assert "coarse" not in json.loads(again.to_json())["ga"], "a warm start searches no coarser"
    # The grasp moved 2 cm: from the earlier best, CMA-ES ends at least as high as a cold run,
    # in fewer evaluations.
    text = (REPO / FRONT).read_text()
    assert text.count("xyz = [0.7, 0.0, 0.85]") == 1
    moved = ikseed.Scenario.from_toml(text.replace("xyz = [0.7, 0.0, 0.85]", "xyz = [0.72, 0.0, 0.85]"),
                                      base_dir=SCENARIOS)
    cold = ikseed.generate_seeds(moved, cache_dir=cache_dir, optimizer="cmaes")
    warm = ikseed.generate_seeds(moved, cache_dir=cache_dir, optimizer="cmaes", warm_start=first)
    evaluations = [json.loads(s.to_json())["ga"]["evaluations"] for s in (cold, warm)]
    assert warm.fitness >= cold.fitness > 0 and evaluations[1] < evaluations[0], (warm, cold, evaluations)
    # Seeds of another robot, or with a gene missing, name what is wrong (and the file).
    doc = json.loads(first.to_json())
    other = dict(doc, robot="pr2")
    with pytest.raises(ikseed.SeedError, match='made for robot "pr2"'):
        ikseed.generate_seeds(moved, cache_dir=cache_dir, optimizer="cmaes", warm_start=ikseed.Seeds(json.dumps(other)))
    doc["best"]["genes"] = doc["best"]["genes"][1:]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ikseed.SeedError, match=r"bad\.json.*gene 'base_y_joint' is missing"):
        ikseed.generate_seeds(moved, cache_dir=cache_dir, warm_start=tmp_path / "bad.json")


def test_robust_fitness_equals_the_cli(in_repo, cli, cache_dir, tmp_path):
    run_cli(cli, "seed", "--scenario", FRONT, "--out", tmp_path, "--map-cache", cache_dir, "--quiet",
            "--fitness", "robust", "--generations", 20)
    seeds = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, fitness="robust", generations=20)
    assert seeds.to_json() == (tmp_path / "seeds.json").read_text(), "seeds.json, byte for byte"
    doc = json.loads(seeds.to_json())
    assert doc["fitness"] == {"copies": "faces", "kind": "robust", "scale": 1.5}
    assert seeds.fitness <= seeds.paper_fitness and seeds.feasible
    with pytest.raises(ValueError, match="sturdy"):
        ikseed.generate_seeds(ikseed.Scenario.load(FRONT), cache_dir=cache_dir, fitness="sturdy")


def test_evaluate_several_runs_equals_the_cli(in_repo, cli, cache_dir, tmp_path):
    out = tmp_path / "eval"
    run_cli(cli, "eval", "--scenario", FRONT, "--trials", 20, "--generations", "2,4", "--ga-seeds", "1,2",
            "--baselines", "none", "--mode", "local", "--fitness", "robust", "--out", out, "--map-cache", cache_dir,
            "--quiet")
    want = json.loads((out / "results.json").read_text())
    got = ikseed.evaluate(ikseed.Scenario.load(FRONT), trials=20, generations=[2, 4], ga_seeds=[1, 2],
                          baselines=["none"], mode="local", fitness="robust", cache_dir=cache_dir)
    assert got == want
    assert [s["name"] for s in got[0]["seeds"]] == ["GA 1: gen 2", "GA 1: gen 4", "GA 2: gen 2", "GA 2: gen 4"]
    assert all(set(s["fitness_by_kind"]) == {"paper", "robust"} for s in got[0]["seeds"])
    with pytest.raises(ValueError, match="nelder"):
        ikseed.evaluate(ikseed.Scenario.load(FRONT), optimizer="nelder", cache_dir=cache_dir)
    with pytest.raises(ValueError, match="ga_seeds: 1 is given twice"):
        ikseed.evaluate(ikseed.Scenario.load(FRONT), ga_seeds=[1, 1], cache_dir=cache_dir)


def test_seed_goodness_equals_the_goodness_function(in_repo, cli_seeds):
    seeds = ikseed.Seeds.load(cli_seeds)
    model = ikseed.Model.from_urdf(REPO / "data/robots/seednoid/seednoid.urdf")
    arm = ["r_shoulder_p_joint", "r_shoulder_r_joint", "r_shoulder_y_joint", "r_elbow_joint",
           "r_wrist_y_joint", "r_wrist_p_joint", "r_wrist_r_joint", "r_hand_y_joint"]
    online = ["waist_y_joint", "waist_p_joint"] + arm
    for step in seeds.steps:
        g = ikseed.goodness(model, seeds.states[step], "r_eef_grasp_link", online)
        assert g == pytest.approx(seeds.goodness[step][0], rel=1e-9)


def test_evaluate_equals_the_cli(in_repo, cli, cli_seeds, cache_dir, tmp_path):
    out = tmp_path / "eval"
    run_cli(cli, "eval", "--scenario", FRONT, "--seeds", cli_seeds, "--trials", 40, "--baselines", "mid,zero",
            "--full-iters", 500, "--out", out, "--map-cache", cache_dir, "--quiet")
    want = json.loads((out / "results.json").read_text())
    with pytest.warns(UserWarning, match=r"baseline 'zero' skipped: 0 is outside gene 'ankle_joint'"):
        got = ikseed.evaluate(ikseed.Scenario.load(FRONT), ikseed.Seeds.load(cli_seeds), trials=40,
                              baselines=["mid", "zero"], full_iters=500, cache_dir=cache_dir)
    assert got == want
    assert [e["mode"] for e in got] == ["local", "full"]
    assert got[0]["seeds"][0]["name"] == "gen 7" and got[0]["trials"] == 40
    # The path of a seeds.json works as well, and so does a GA run's snapshot.
    assert ikseed.evaluate(ikseed.Scenario.load(FRONT), cli_seeds, trials=40, baselines=["mid"],
                           full_iters=500, cache_dir=cache_dir) == want
    out2 = tmp_path / "eval2"
    run_cli(cli, "eval", "--scenario", FRONT, "--generations", "7", "--trials", 20, "--baselines", "none",
            "--mode", "local", "--out", out2, "--map-cache", cache_dir, "--quiet")
    got2 = ikseed.evaluate(ikseed.Scenario.load(FRONT), generations=[7], trials=20, baselines=[], mode="local",
                           cache_dir=cache_dir)
    assert got2 == json.loads((out2 / "results.json").read_text())


def test_scenarios_from_dicts_check_as_files_do(in_repo, cache_dir):
    tomllib = pytest.importorskip("tomllib", reason="tomllib needs Python 3.11")
    with open(FRONT, "rb") as f:
        fields = tomllib.load(f)
    fields["robot"] = {k: str((REPO / "data/scenarios" / v).resolve()) for k, v in fields["robot"].items()}
    from_dict = ikseed.Scenario.from_dict(fields)
    assert str(from_dict.path) == "<dict>" and from_dict.name == "front-grasp"
    a = ikseed.generate_seeds(from_dict, generations=30, cache_dir=cache_dir).document
    b = ikseed.generate_seeds(ikseed.Scenario.load(FRONT), generations=30, cache_dir=cache_dir).document
    assert a.pop("scenario_file") == "<dict>" and b.pop("scenario_file") == FRONT
    assert a == b
    with pytest.raises(ikseed.ScenarioError, match="(?s)<dict>: TOML parse error.*unknown field `colour`"):
        ikseed.Scenario.from_dict({**fields, "colour": "red"})
    bad = json.loads(json.dumps(fields))
    bad["gene"][0]["range"] = [1.0, -1.0]
    with pytest.raises(ikseed.ScenarioError, match=r"gene\[0\]"):
        ikseed.Scenario.from_dict(bad)
    unknown = json.loads(json.dumps(fields))
    unknown["gene"][0]["joint"] = "no_such_joint"
    with pytest.raises(ikseed.ScenarioError, match="no_such_joint"):
        ikseed.generate_seeds(ikseed.Scenario.from_dict(unknown), generations=1, cache_dir=cache_dir)
    with pytest.raises(TypeError, match="robot.urdf: a object cannot be a TOML value"):
        ikseed.Scenario.from_dict({**fields, "robot": {"urdf": object()}})


def test_progress_exceptions_and_ctrl_c_stop_the_ga(in_repo, cache_dir):
    sc = ikseed.Scenario.load(FRONT)

    class Stop(Exception):
        pass

    def progress(g, f):
        if g == 5:
            raise Stop("at generation 5")

    with pytest.raises(Stop, match="at generation 5"):
        ikseed.generate_seeds(sc, progress=progress, cache_dir=cache_dir)
    # Ctrl-C (SIGINT) in the middle of a long run ends it at the end of a generation. Python
    # turns SIGINT into KeyboardInterrupt only when its parent left SIGINT alone: a suite started
    # in the background by a shell without job control inherits it ignored, so the test sets
    # Python's handler for its duration.
    seen = []
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            ikseed.generate_seeds(sc, generations=100_000, cache_dir=cache_dir, progress=lambda g, f: seen.append(g))
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - t0 < 10 and 0 < len(seen) < 100_000


def test_errors_name_the_input(in_repo, cache_dir, tmp_path):
    with pytest.raises(ikseed.ScenarioError, match="missing.toml"):
        ikseed.Scenario.load(tmp_path / "missing.toml")
    sc = ikseed.Scenario.load(FRONT)
    with pytest.raises(ValueError, match="trials must be from 1 to 1000000"):
        ikseed.evaluate(sc, trials=0)
    with pytest.raises(ValueError, match="generation 400 is past the scenario's last, 300"):
        ikseed.evaluate(sc, generations=[400])
    with pytest.raises(ValueError, match="unknown baseline 'best'"):
        ikseed.evaluate(sc, baselines=["best"])
    with pytest.raises(ValueError, match="mode: 'fast'"):
        ikseed.evaluate(sc, mode="fast")
    with pytest.raises(ikseed.SeedError, match="format"):
        ikseed.Seeds('{"format": "other"}')
    doc = json.dumps({"format": "ikseed-seeds-1", "scenario": "pouring", "robot": "seednoid"})
    with pytest.raises(ikseed.SeedError, match="the seeds were made for scenario \"pouring\""):
        ikseed.evaluate(sc, ikseed.Seeds(doc), trials=1, cache_dir=cache_dir)
