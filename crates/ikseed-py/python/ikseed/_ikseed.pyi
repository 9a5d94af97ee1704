"""Type stubs of ikseed's native module (`ikseed._ikseed`); `ikseed` re-exports every name."""

import os
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, "os.PathLike[str]"]
ArrayLike = npt.ArrayLike
Config = Union[npt.ArrayLike, Dict[str, float]]
"""A configuration: one float per variable (`Model.variables` order), or `{joint: value}` (the others 0)."""

class Error(Exception):
    """The base class of every error ikseed raises; its message is the Rust error's."""

class UrdfError(Error):
    """A robot model that cannot be loaded, or a link or joint name it does not have."""

class ScenarioError(Error):
    """A scenario that cannot be read, or that does not fit its robot (the message names the field)."""

class ArmError(Error):
    """An arms file that cannot be read, or an arm that does not fit the robot."""

class MapError(Error):
    """A reachability map that cannot be built, opened or read."""

class CollisionError(Error):
    """Collision geometry, an SRDF or an environment that cannot be loaded."""

class IkError(Error):
    """An IK solver built or called with bad input (an unreachable target is a result, not an error)."""

class GoodnessError(Error):
    """A goodness measure built or evaluated with bad input."""

class SeedError(Error):
    """The seed generator or the evaluation refused its input (a seeds document, a GA setting)."""

class Model:
    """A robot model loaded from a URDF: its variables (the values a configuration holds, named by
    URDF joint name; `joint/x`, ... for planar and floating joints), limits, forward kinematics and
    geometric Jacobians. Immutable; share it between threads."""

    @staticmethod
    def from_urdf(
        path: PathLike,
        virtual_base: Optional[str] = None,
        mesh_path: Sequence[PathLike] = (),
        strict: bool = False,
        virtual_base_origin: Optional[Tuple[float, float, float]] = None,
    ) -> "Model":
        """Loads a URDF file. `virtual_base`: `"planar"` (x, y, theta) or `"xyz-theta"` adds a
        mobile base in front of the root link (joints `base_x_joint`, ..., root `world`), placed at
        `virtual_base_origin`; `mesh_path`: folders for `package://` meshes, used by
        `CollisionChecker`; `strict`: refuse what urdfdom tolerates (otherwise a warning)."""
    @staticmethod
    def from_urdf_string(
        text: str,
        virtual_base: Optional[str] = None,
        mesh_path: Sequence[PathLike] = (),
        strict: bool = False,
        virtual_base_origin: Optional[Tuple[float, float, float]] = None,
    ) -> "Model":
        """Loads a URDF from its text (as `from_urdf`)."""
    @property
    def name(self) -> str:
        """The robot's name."""
    @property
    def path(self) -> Optional[Path]:
        """The URDF file, if the model was loaded from one."""
    @property
    def variables(self) -> List[str]:
        """The variables in configuration order."""
    @property
    def num_variables(self) -> int:
        """The number of variables."""
    @property
    def limits(self) -> np.ndarray:
        """Shape `(num_variables, 2)`: lower and upper limits (`-inf`/`inf` when unlimited)."""
    @property
    def links(self) -> List[str]:
        """The link names."""
    @property
    def joints(self) -> List[str]:
        """The joint names (fixed, mimic and virtual-base joints included)."""
    @property
    def root(self) -> str:
        """The root link (`world` with a virtual base)."""
    @property
    def warnings(self) -> List[str]:
        """What the loader tolerated, one sentence each."""
    @property
    def mesh_path(self) -> List[Path]:
        """The mesh folders given when loading."""
    @property
    def fingerprint(self) -> str:
        """The fingerprint of everything kinematic (hexadecimal), as seeds.json records it."""
    def zero_configuration(self) -> np.ndarray:
        """Every variable at 0."""
    def mid_configuration(self) -> np.ndarray:
        """Every bounded variable at the middle of its range, the others at 0."""
    def configuration(self, named: Dict[str, float], base: Optional[Config] = None) -> np.ndarray:
        """A configuration from values by joint name, the others from `base` (default 0)."""
    def variables_between(self, base: str, tip: str) -> List[str]:
        """The variables that move link `tip` relative to link `base`."""
    def fk(self, q: Config, link: str) -> np.ndarray:
        """The pose of `link` in the root frame at `q`: a 4x4 homogeneous matrix."""
    def fk_many(self, Q: ArrayLike, link: str) -> np.ndarray:
        """The poses of `link` at every row of `Q` (shape `(n, num_variables)`): shape `(n, 4, 4)`."""
    def fk_all(self, q: Config) -> Dict[str, np.ndarray]:
        """The pose of every link at `q`, by link name."""
    def jacobian(self, q: Config, tip: str, base: Optional[str] = None, frame: str = "world") -> np.ndarray:
        """The geometric Jacobian of link `tip` at `q`, shape `(6, num_variables)`: rows vx, vy, vz,
        wx, wy, wz of the tip's origin, a column per variable (zero for those that do not move it).
        `base`: the Jacobian of the tip relative to that link (default the root). `frame`: the
        rows' frame: `"world"` (the root's axes: Pinocchio's LOCAL_WORLD_ALIGNED), `"base"` (the
        base link's axes) or `"local"` (the tip's axes: Pinocchio's LOCAL)."""

class IkResult:
    """The result of one IK solve."""

    status: str
    """`converged`, or the budget that ran out: `iterations`, `timeout`, `stalled`."""
    converged: bool
    """Whether every tip is within the tolerances (and every joint inside its limits)."""
    q: np.ndarray
    """The configuration: the seed with the active joints replaced (the best found if not converged)."""
    position_error: float
    """The largest position error component over the tips (m)."""
    rotation_error: float
    """The largest rotation error component (of `log3(R*^T R)`) over the tips (rad)."""
    iterations: int
    """Iterations used, over all restarts."""
    restarts: int
    """Random restarts used."""
    elapsed: float
    """The solve's own wall time (s)."""
    @property
    def joints(self) -> Dict[str, float]:
        """The active joints' values by name."""
    def __bool__(self) -> bool:
        """True when converged."""

class SolveManyResult(TypedDict):
    q: np.ndarray
    status: List[str]
    converged: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    iterations: np.ndarray
    restarts: np.ndarray
    elapsed: np.ndarray

class IkSolver:
    """Numerical IK (damped least squares with an active set for the limits and seeded random
    restarts) for tips below one base link, moving a chosen set of joints; the others stay at
    the seed's values. Targets are in the base link's frame: a 4x4 pose, `(x, y, z, qx, qy, qz,
    qw)`, or a position `(x, y, z)` (orientation free)."""

    def __init__(
        self,
        model: Model,
        base: str,
        tips: Union[str, Sequence[str]],
        active: Optional[Sequence[str]] = None,
        tol: float = 1e-5,
        rotation_tol: Optional[float] = None,
        max_iterations: int = 2000,
        restarts: bool = True,
        rng_seed: int = 0,
        timeout: Optional[float] = None,
        attempt_iterations: int = 60,
        stall_iterations: int = 4,
        stop_on_stall: bool = False,
    ) -> None:
        """`active`: the joints IK may move (default: every joint that moves a tip); `tol` and
        `rotation_tol` (default `tol`): every component of each tip's position (m) and rotation
        (rad) error must be within them; `max_iterations` over all restarts; `timeout` (s) makes
        results depend on the machine's speed."""
    @property
    def base(self) -> str:
        """The base link."""
    @property
    def tips(self) -> List[str]:
        """The tip links, in target order."""
    @property
    def active(self) -> List[str]:
        """The joints the solver moves."""
    @property
    def variables(self) -> List[str]:
        """The model's variables (the order of seeds and results)."""
    def solve(self, target: ArrayLike, seed: Optional[Config] = None) -> IkResult:
        """Solves from `seed` (default: mid-range) for one target per tip (an array of shape
        `(4, 4)`, `(7,)` or `(3,)` for one tip; `(t, ...)` or a list of `t` targets for `t` tips)."""
    def solve_many(
        self, targets: ArrayLike, seeds: Optional[ArrayLike] = None, threads: Optional[int] = None
    ) -> SolveManyResult:
        """Solves `n` problems in parallel with the GIL released: `targets` of shape `(n, 4, 4)`,
        `(n, 7)` or `(n, 3)` (`(n, t, ...)` for `t` tips); `seeds` one configuration for all or
        `(n, num_variables)`. Solve `i` draws its restarts from random stream `i`, as
        `ikseed ik batch` does, so results do not depend on `threads`."""
    def random_seeds(self, n: int, rng_seed: int = 0, base: Optional[Config] = None) -> np.ndarray:
        """`n` random seeds, shape `(n, num_variables)`: `base` (default mid-range) with the
        active joints drawn as a restart draws them (`ikseed ik batch --seed random`)."""

class GoodnessEvaluator:
    """A measure of robot states over one or several tips (the minimum over them), computed from
    the Jacobian columns of the `online` joints (those IK may move) and their limits."""

    def __init__(
        self,
        model: Model,
        tips: Union[str, Sequence[str]],
        online: Sequence[str],
        measure: str = "paper",
        d_max: float = 0.25,
        w: float = 1.0,
        k: float = 1.0,
    ) -> None:
        """`measure`: `paper` (the goodness `sqrt(det(J~ J~^T))`, `J~ = W_x^-1 J W_q`, with
        `d_max` and `w`), `yoshikawa`, `inverse-condition`, `manip1`, `manip2` (TRAC-IK's, with
        gain `k`)."""
    @property
    def measure(self) -> str:
        """The measure's name."""
    @property
    def tips(self) -> List[str]:
        """The tip links."""
    @property
    def online(self) -> List[str]:
        """The joints whose columns count."""
    def evaluate(self, q: Config) -> float:
        """The minimum of the measure over the tips at `q`."""
    def evaluate_each(self, q: Config) -> np.ndarray:
        """The measure of each tip at `q`."""
    def evaluate_many(self, Q: ArrayLike) -> np.ndarray:
        """`evaluate` of every row of `Q` (shape `(n, num_variables)`), four at a time."""

def goodness(
    model: Model, q: Config, tips: Union[str, Sequence[str]], online: Sequence[str], d_max: float = 0.25, w: float = 1.0
) -> float:
    """The paper's goodness of `q`: the minimum over `tips` of `sqrt(det(J~ J~^T))` over the
    `online` joints' columns (0 when one of them is at a limit)."""

def manipulability(
    model: Model,
    q: Config,
    tips: Union[str, Sequence[str]],
    online: Sequence[str],
    measure: str = "yoshikawa",
    k: float = 1.0,
) -> float:
    """Another measure of `q` (`yoshikawa`, `inverse-condition`, `manip1`, `manip2`, or `paper`
    with its defaults): the minimum over `tips`."""

class ReachMap:
    """A reachability map of one arm (its sampled joints' grid, binned by wrist centre) with the
    arm's completion (the spherical-wrist solver, or a pose map's local IK): the arm states for a
    hand pose."""

    @staticmethod
    def open(model: Model, path: PathLike, pose_angle_deg: Optional[float] = None) -> "ReachMap":
        """Opens a map file built for an arm of `model` (another robot or URDF version is refused).
        `pose_angle_deg`: a pose map's query angle (default 30; an error for a spherical-wrist map)."""
    @staticmethod
    def build(
        model: Model,
        arm: str,
        path: PathLike,
        arms: Optional[PathLike] = None,
        step_deg: Optional[float] = None,
        step_mm: float = 10.0,
        cell: float = 0.05,
        subdivisions: int = 1,
        memory_gib: float = 4.0,
        threads: Optional[int] = None,
        progress: Optional[Callable[[str, int, int], Any]] = None,
        pose_angle_deg: Optional[float] = None,
    ) -> "ReachMap":
        """Builds the map of arm `arm` of the arms file `arms` (default: `arms.toml` beside the
        URDF) into `path` (atomically; byte-identical for any `threads`) and opens it, as
        `ikseed map build` does; `step_deg` defaults to 2 degrees, 30 for a pose-map arm.
        `progress(stage, done, total)` is called at most every 0.1 s. The GIL is released;
        Ctrl-C stops the build."""
    def query(self, pose: ArrayLike, radius: Optional[float] = None, frame: str = "hand") -> np.ndarray:
        """The arm states for a pose (4x4 or `(x, y, z, qx, qy, qz, qw)`) of the hand link
        (`frame="hand"`) or grasp link (`"grasp"`) in the arm-base frame: every map sample within
        `radius` (m; default 0.01, a pose map's 0.05) of the wrist centre it demands completed by
        both wrist branches inside the limits, or, for a pose map, every sample within `radius` of
        the grasp point and `pose_angle_deg` of the orientation completed by a local IK:
        shape `(n, len(joint_names))`."""
    @property
    def completion(self) -> str:
        """`"spherical-wrist"` or `"pose-map"`."""
    @property
    def pose_angle_deg(self) -> Optional[float]:
        """A pose map's query angle (degrees); None for a spherical-wrist map."""
    @property
    def joint_names(self) -> List[str]:
        """The columns of `query`: the sampled joints, then every wrist joint."""
    @property
    def arm(self) -> str:
        """The arm's name."""
    @property
    def base_link(self) -> str:
        """The arm-base link (query poses are in its frame)."""
    @property
    def hand_link(self) -> str:
        """The hand link."""
    @property
    def grasp_link(self) -> Optional[str]:
        """The grasp link, if the arm has one."""
    @property
    def num_samples(self) -> int:
        """The number of samples."""
    @property
    def num_cells(self) -> int:
        """The number of non-empty cells."""
    @property
    def file_len(self) -> int:
        """The file's length in bytes."""
    @property
    def path(self) -> Optional[Path]:
        """The map file."""

class Proximity(TypedDict):
    distance: float
    pair: Tuple[str, str]
    points: Optional[np.ndarray]

class CollisionChecker:
    """Self and environment collision of a model's `<collision>` shapes (meshes as convex hulls).
    Adjacent links are never checked; `srdf`/`acm` remove more pairs."""

    def __init__(
        self,
        model: Model,
        srdf: Optional[PathLike] = None,
        acm: Optional[PathLike] = None,
        env: Union[PathLike, Sequence[Dict[str, Any]], None] = None,
        margin: float = 0.0,
        mesh_path: Sequence[PathLike] = (),
        strict: bool = False,
    ) -> None:
        """`srdf`, `acm`: SRDF files whose `<disable_collisions>` pairs are skipped (MoveIt's, or
        `ikseed collide acm`'s); `env`: an environment TOML (`[[object]]` tables) or a list of
        dicts with the same keys; `margin` (m): pairs closer count as colliding; `mesh_path`:
        mesh folders after the model's."""
    def check(self, q: Config) -> bool:
        """Whether the robot at `q` collides with itself or an object."""
    def colliding_pairs(self, q: Config) -> List[Tuple[str, str]]:
        """The colliding pairs at `q`, by link or object name."""
    def distance(self, q: Config) -> Optional[Proximity]:
        """The closest pair at `q` and its distance (0 when touching); None when no pair is checked."""
    def check_many(self, Q: ArrayLike, threads: Optional[int] = None) -> np.ndarray:
        """`check` of every row of `Q`, in parallel with the GIL released: a bool array."""
    @property
    def objects(self) -> List[str]:
        """The environment objects' names."""
    @property
    def checked_pairs(self) -> List[Tuple[str, str]]:
        """The link pairs checked."""
    @property
    def margin(self) -> float:
        """The margin (m)."""

class Scenario:
    """A scenario (`docs/scenarios.md`): the robot, time steps with hand targets, genes, online
    joints, and the settings of goodness, the GA, maps, collision and the evaluation."""

    @staticmethod
    def load(path: PathLike) -> "Scenario":
        """Reads a scenario TOML file; relative paths in it resolve from its folder."""
    @staticmethod
    def from_dict(fields: Dict[str, Any], base_dir: Optional[PathLike] = None) -> "Scenario":
        """A scenario from the TOML file's fields as a dict (`{"name": ..., "robot": {...},
        "gene": [...], "step": [...]}`), checked as a file is; relative paths resolve against
        `base_dir` (default: the current folder); errors name `<dict>`."""
    @staticmethod
    def from_toml(text: str, base_dir: Optional[PathLike] = None) -> "Scenario":
        """A scenario from TOML text (as `from_dict`; errors name `<string>`)."""
    def with_radius(self, radius: float) -> "Scenario":
        """The same scenario with another candidate radius (m), checked as `map.radius` is."""
    @property
    def name(self) -> str:
        """The name."""
    @property
    def description(self) -> str:
        """The description."""
    @property
    def path(self) -> Path:
        """The file (`<dict>`, `<string>` when made from one)."""
    @property
    def urdf(self) -> Path:
        """The robot's URDF."""
    @property
    def arms(self) -> Path:
        """The arms file."""
    @property
    def radius(self) -> float:
        """The candidate radius (m)."""
    @property
    def generations(self) -> int:
        """The GA's generations."""
    @property
    def population(self) -> int:
        """The GA's population."""
    @property
    def rng_seed(self) -> int:
        """The GA's seed."""
    @property
    def snapshots(self) -> List[int]:
        """The snapshot generations."""
    @property
    def steps(self) -> List[str]:
        """The steps' names."""
    @property
    def seeded_steps(self) -> List[str]:
        """The names of the steps that get a seed."""
    @property
    def measure(self) -> str:
        """The measure that scores candidates."""

def generate_seeds_json(scenario: Scenario, **options: Any) -> str:
    """The text of seeds.json for a run of the seed generator: `ikseed.generate_seeds` wraps it
    (the options are its keyword arguments)."""

def evaluate_json(scenario: Scenario, seeds: Optional[str] = None, seeds_path: Optional[str] = None, **options: Any) -> str:
    """The text of results.json for the seeds of a seeds.json text (`seeds`, named `seeds_path`
    in errors) or of a GA run: `ikseed.evaluate` wraps it (the options are its keyword
    arguments)."""

def scene(
    seeds_path: PathLike,
    scenario_path: Union["Scenario", PathLike, None] = None,
    mesh_path: Sequence[PathLike] = (),
    seeds_text: Optional[str] = None,
    format: str = "json",
) -> Union[str, bytes]:
    """The pictures of the best seeds of a seeds.json (its text `seeds_text`, else the file
    `seeds_path`) on `scenario_path` (an `ikseed.Scenario` or a path; else the scenario file the
    seeds record), in one `format`: "json" the `ikseed-scene-1` document that `ikseed.viz` shows
    (every body as a triangle mesh in its own frame, and per step the bodies' world poses and the
    target and hand frames), "svg" the poses.svg of `ikseed view` (front, side and top views of
    every seeded step), "glb" its scene.glb (binary glTF 2.0, bytes)."""
