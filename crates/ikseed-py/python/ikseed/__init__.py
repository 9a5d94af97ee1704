"""ikseed: good initial guesses (seeds) for numerical IK of dual-arm mobile robots.

A thin layer over the ikseed Rust crates: URDF models with FK and Jacobians (`Model`), numerical
IK (`IkSolver`), the paper's goodness and other manipulability measures (`goodness`,
`manipulability`, `GoodnessEvaluator`), reachability maps (`ReachMap`), collision checks
(`CollisionChecker`), scenarios (`Scenario`), the seed generator (`generate_seeds` -> `Seeds`)
and the paper's evaluation (`evaluate`). Joints and links go by their URDF names; arrays are
float64 numpy arrays. Every error is an `ikseed.Error` (`UrdfError`, `ScenarioError`, ...) with
the Rust message, which names the file, field, joint or link at fault. The API: docs/python.md.
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _ikseed
from ._ikseed import (
    ArmError,
    CollisionChecker,
    CollisionError,
    Error,
    GoodnessError,
    GoodnessEvaluator,
    IkError,
    IkResult,
    IkSolver,
    MapError,
    Model,
    ReachMap,
    Scenario,
    ScenarioError,
    SeedError,
    UrdfError,
    goodness,
    manipulability,
)

__version__: str = _ikseed.__version__

__all__ = [
    "ArmError",
    "CollisionChecker",
    "CollisionError",
    "Error",
    "GoodnessError",
    "GoodnessEvaluator",
    "IkError",
    "IkResult",
    "IkSolver",
    "MapError",
    "Model",
    "ReachMap",
    "Scenario",
    "ScenarioError",
    "SeedError",
    "Seeds",
    "UrdfError",
    "evaluate",
    "generate_seeds",
    "goodness",
    "manipulability",
]

PathLike = Union[str, "os.PathLike[str]"]

SEEDS_FORMAT = "ikseed-seeds-1"


class Seeds:
    """The seeds of a run of the seed generator: the document `ikseed seed` writes as seeds.json.

    `document` is the whole document as Python values; the properties give its parts: the best
    state of every seeded step as a dict (`states`) and as an array (`array`, rows in `steps`
    order, columns in `variables` order), the fitness, the best fitness of every generation
    (`history`) and the snapshots. `to_json()` is the text of seeds.json, byte for byte.
    """

    def __init__(self, text: str) -> None:
        """Seeds from the text of a seeds.json (`Seeds.load` reads a file)."""
        try:
            document = json.loads(text)
        except json.JSONDecodeError as e:
            raise SeedError(f"<seeds>: not JSON: {e}") from None
        if not isinstance(document, dict) or document.get("format") != SEEDS_FORMAT:
            found = document.get("format") if isinstance(document, dict) else type(document).__name__
            raise SeedError(f'<seeds>: format: {found!r} is not "{SEEDS_FORMAT}"')
        self._text = text
        self.document: Dict[str, Any] = document

    @classmethod
    def load(cls, path: PathLike) -> "Seeds":
        """Reads a seeds.json file."""
        with open(path, encoding="utf-8") as f:
            return cls(f.read())

    def save(self, path: PathLike) -> None:
        """Writes the document (the text of `to_json()`) to a file."""
        with open(path, "w", encoding="utf-8") as f:
            f.write(self._text)

    def to_json(self) -> str:
        """The text of seeds.json, as `ikseed seed` writes it."""
        return self._text

    @property
    def scenario(self) -> str:
        """The scenario's name."""
        return self.document["scenario"]

    @property
    def robot(self) -> str:
        """The robot's name."""
        return self.document["robot"]

    @property
    def variables(self) -> List[str]:
        """Every variable of the model, in configuration order (the columns of `array`)."""
        return list(self.document["variables"])

    @property
    def fitness(self) -> float:
        """The best fitness the run maximised: the minimum weighted goodness over all targets
        (and, with the robust fitness, over their perturbed copies); negative when infeasible."""
        return float(self.document["best"]["fitness"])

    @property
    def paper_fitness(self) -> float:
        """The paper's fitness of the best seeds (the same as `fitness` unless the run
        maximised the robust one)."""
        return float(self.document["best"].get("paper_fitness", self.document["best"]["fitness"]))

    @property
    def feasible(self) -> bool:
        """Whether every target of every seeded step has a collision-free seed."""
        return self.paper_fitness > 0 and all(s["state"] is not None for s in self.document["best"]["steps"])

    @property
    def best_generation(self) -> int:
        """The generation that found the best seeds."""
        return int(self.document["best_generation"])

    @property
    def history(self) -> np.ndarray:
        """The best fitness of every generation, generation 0 first."""
        return np.asarray(self.document["history"], dtype=np.float64)

    @property
    def genes(self) -> Dict[str, float]:
        """The best genes by name (`joint`, or `joint@step` for a per-step gene)."""
        return {g["name"]: g["value"] for g in self.document["best"]["genes"]}

    @property
    def steps(self) -> List[str]:
        """The seeded steps' names, in scenario order (the rows of `array`)."""
        return [s["name"] for s in self.document["best"]["steps"]]

    @property
    def states(self) -> Dict[str, Optional[Dict[str, float]]]:
        """The best full robot state of each seeded step by joint name (None without a seed)."""
        return {s["name"]: s["state"] for s in self.document["best"]["steps"]}

    @property
    def goodness(self) -> Dict[str, List[float]]:
        """The goodness of each target of each seeded step."""
        return {s["name"]: list(s["goodness"]) for s in self.document["best"]["steps"]}

    @property
    def array(self) -> np.ndarray:
        """The best states, shape `(len(steps), len(variables))`; a row of NaN where a step has none."""
        names = self.variables
        rows = [
            [np.nan] * len(names) if s["state"] is None else [s["state"][n] for n in names]
            for s in self.document["best"]["steps"]
        ]
        return np.asarray(rows, dtype=np.float64).reshape(len(rows), len(names))

    def state(self, step: str) -> np.ndarray:
        """The best state of one seeded step, in `variables` order."""
        for s in self.document["best"]["steps"]:
            if s["name"] == step:
                if s["state"] is None:
                    raise SeedError(f"step '{step}' has no collision-free seed")
                return np.asarray([s["state"][n] for n in self.variables], dtype=np.float64)
        raise SeedError(f"no seeded step is named '{step}' (the steps are: {', '.join(self.steps)})")

    @property
    def snapshots(self) -> List[Dict[str, Any]]:
        """The best seeds at the scenario's snapshot generations (as in seeds.json)."""
        return list(self.document["snapshots"])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Seeds) and self._text == other._text

    def __hash__(self) -> int:
        return hash(self._text)

    def __repr__(self) -> str:
        return (
            f"Seeds(scenario={self.scenario!r}, fitness={self.fitness:.4e}, "
            f"best_generation={self.best_generation}, steps={self.steps})"
        )

    def __reduce__(self):  # pickling (Ray, multiprocessing): the text is the whole value
        return (Seeds, (self._text,))


def _seeds_text(seeds: Union[Seeds, PathLike, None]) -> Tuple[Optional[str], Optional[str]]:
    """The seeds.json text of `seeds` (a `Seeds`, or a path, read here) and the path, if any."""
    if seeds is None:
        return None, None
    if isinstance(seeds, Seeds):
        return seeds.to_json(), None
    path = os.fspath(seeds)
    with open(path, encoding="utf-8") as f:
        return f.read(), path


def generate_seeds(
    scenario: Scenario,
    rng_seed: Optional[int] = None,
    threads: Optional[int] = None,
    generations: Optional[int] = None,
    radius: Optional[float] = None,
    cache_dir: Optional[PathLike] = None,
    candidate_cache_mib: Optional[int] = None,
    progress: Optional[Callable[[int, float], Any]] = None,
    optimizer: Optional[str] = None,
    fitness: Optional[str] = None,
    warm_start: Union[Seeds, PathLike, None] = None,
) -> Seeds:
    """Runs the seed generator on `scenario`, as `ikseed seed` does, and returns its seeds.

    `optimizer` overrides the scenario's `[optimizer] method`: `"ga"` (the paper's GA) or
    `"cmaes"` (CMA-ES with restarts, stopping when converged; `progress` then counts
    iterations). `fitness` overrides its `[fitness] kind`: `"paper"` or `"robust"` (the
    minimum over the targets and perturbed copies of them, docs/scenarios.md).

    `warm_start` (an earlier run's `Seeds`, or the path of its seeds.json) starts the run from
    that run's best genes, matched by name, as `ikseed seed --warm-start`: after a target moved
    a little, CMA-ES then searches near them with small steps and no coarse search or restarts
    (the GA puts them in its first population). Seeds of another robot, or without one of the
    scenario's genes, raise `SeedError`.

    `rng_seed`, `generations` and `radius` override the scenario's `ga.seed`, `ga.generations`
    and `map.radius`; `threads` is the number of worker threads (default: all cores; results do
    not depend on it); `cache_dir` is where reachability maps and collision matrices are cached
    (default: `$IKSEED_CACHE_DIR`, else `~/.cache/ikseed`; maps are built on first use);
    `progress(generation, best_fitness)` is called after every generation. The GIL is released
    while it runs; Ctrl-C (or an exception raised by `progress`) stops the GA at the end of the
    generation and is raised. A run with no feasible seed returns its seeds all the same
    (`Seeds.feasible` is False, the fitness negative).
    """
    warm_text, warm_path = _seeds_text(warm_start)
    text = _ikseed.generate_seeds_json(
        scenario,
        rng_seed=rng_seed,
        threads=threads,
        generations=generations,
        radius=radius,
        cache_dir=cache_dir,
        candidate_cache_mib=candidate_cache_mib,
        progress=progress,
        optimizer=optimizer,
        fitness=fitness,
        warm_start=warm_text,
        warm_start_path=warm_path,
    )
    return Seeds(text)


def evaluate(
    scenario: Scenario,
    seeds: Union[Seeds, PathLike, None] = None,
    trials: int = 1000,
    rng_seed: int = 1,
    generations: Optional[Sequence[Union[int, str]]] = None,
    baselines: Iterable[str] = ("random", "mid", "zero"),
    mode: str = "both",
    local_iters: int = 100,
    full_iters: int = 2000,
    radius: Optional[float] = None,
    threads: Optional[int] = None,
    cache_dir: Optional[PathLike] = None,
    progress: Optional[Callable[[int, float], Any]] = None,
    fitness: Optional[str] = None,
    ga_seeds: Sequence[int] = (),
    optimizer: Optional[str] = None,
) -> List[Dict[str, Any]]:
    """The paper's evaluation, as `ikseed eval` runs it: the tables of results.json.

    Each trial perturbs the scenario's targets (its `[perturbation]`) and solves IK step by step
    from each seed; the result has one entry per IK mode (`mode`: `local`, `full` or `both`),
    each with the success counts per step, in total and for whole trajectories, with 95% Wilson
    intervals, per seed. The seeds: `seeds` (a `Seeds`, or the path of a seeds.json), else a GA
    run's snapshots at `generations` (numbers and `"best"`; default the scenario's snapshots and
    the best) with `rng_seed` as the GA's seed; plus the `baselines` (`random`, `mid`, `zero`;
    one that cannot be made is skipped with a warning). `rng_seed` also seeds the perturbations
    and the IK restarts. `fitness` (`"paper"` or `"robust"`) overrides what the GA maximises and
    `optimizer` (`"ga"` or `"cmaes"`) the optimiser;
    `ga_seeds` runs it once per seed (`"GA s: gen N"` seeds, the rank correlation of each fitness
    kind pooled over the runs, as `--ga-seeds`). Every generated seed has its fitness of both
    kinds (`fitness_by_kind`). The GIL is released; Ctrl-C stops a GA at the end of a generation
    and the trials at the end of an IK mode.
    """
    text, path = _seeds_text(seeds)
    results = _ikseed.evaluate_json(
        scenario,
        seeds=text,
        seeds_path=path,
        trials=trials,
        rng_seed=rng_seed,
        generations=None if generations is None else [str(g) for g in generations],
        baselines=list(baselines),
        mode=mode,
        local_iters=local_iters,
        full_iters=full_iters,
        radius=radius,
        threads=threads,
        cache_dir=cache_dir,
        progress=progress,
        fitness=fitness,
        ga_seeds=[int(s) for s in ga_seeds],
        optimizer=optimizer,
    )
    return json.loads(results)
