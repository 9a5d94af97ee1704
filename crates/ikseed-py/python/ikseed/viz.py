"""Seeing the seeds: an interactive 3D view of a seeds.json in the browser, on viser.

`show(seeds_json)` serves the robot's links and the environment's objects at every step of the
scenario, with a slider over the steps, each step's name and fitness, its target and hand frames,
and the targets' trajectories; `python -m ikseed.viz out/front-grasp/seeds.json` does the same
from a shell. The scene comes from the native module (`ikseed._ikseed.scene`: the meshes
of the links and objects, and the pose of every body in every seeded state) as a document of
format "ikseed-scene-1"; `load_scene` reads it, `show_scene` serves it, `add_scene` puts it on a
viser server of your own.

viser is an optional dependency, imported only when a view is served:
`pip install 'ikseed[viz]'` (from a clone: `pip install './crates/ikseed-py[viz]'`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _ikseed
from ._ikseed import Error

if TYPE_CHECKING:
    import viser

__all__ = ["SCENE_FORMAT", "SceneView", "add_scene", "load_scene", "main", "show", "show_scene"]

SCENE_FORMAT = "ikseed-scene-1"

PathLike = Union[str, "os.PathLike[str]"]

# Frames: small axes; a via-point without a seed shows its targets larger, with an orange origin.
AXES_LENGTH = 0.06
AXES_RADIUS = 0.003
ORIGIN_COLOR = {"target": (230, 200, 20), "hand": (70, 70, 70)}
VIA_AXES_LENGTH = 0.12
VIA_ORIGIN_COLOR = (255, 120, 0)
# The targets' trajectories, one colour per target name in order of first appearance.
TRAJECTORY_COLORS = [(230, 120, 20), (30, 120, 220), (40, 160, 60), (200, 40, 160), (120, 80, 40)]
TRAJECTORY_THICKNESS = 0.004


def _viser() -> Any:
    """The viser module, or an ImportError that says how to install it."""
    try:
        import viser
    except ImportError as e:
        raise ImportError(
            f"ikseed.viz needs viser ({e}): pip install 'ikseed[viz]' "
            "(from a clone: pip install './crates/ikseed-py[viz]')"
        ) from None
    return viser


def load_scene(
    seeds: Any, scenario: Any = None, mesh_path: Sequence[PathLike] = ()
) -> Dict[str, Any]:
    """The scene of a seeds.json, as a dict of format "ikseed-scene-1".

    `seeds` is the path of a seeds.json written by `ikseed seed`, or an `ikseed.Seeds` (what
    `ikseed.generate_seeds` returns); `scenario` an `ikseed.Scenario` or the path of a scenario
    file (default: the file the seeds record in `scenario_file`, relative to the working folder
    as `ikseed seed` was given it); `mesh_path` folders for the robot's `package://` meshes.
    Raises an `ikseed.Error` from the native module, `OSError` for a missing file, `ValueError`
    for a document that is no scene, `TypeError` for a `seeds` that is neither.
    """
    from . import Scenario, Seeds

    text: Optional[str] = None
    if isinstance(seeds, Seeds):
        path, text = "<seeds>", seeds.to_json()
    elif isinstance(seeds, (str, os.PathLike)):
        path = os.fspath(seeds)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"{path}: no such file")
    else:
        raise TypeError(
            f"seeds: expected the path of a seeds.json or an ikseed.Seeds, got {type(seeds).__name__}"
        )
    if scenario is not None and not isinstance(scenario, Scenario):
        scenario = os.fspath(scenario)
    text = _ikseed.scene(path, scenario, [os.fspath(p) for p in mesh_path], text)
    try:
        scene = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: the scene is not JSON: {e}") from None
    _check_format(scene, path)
    return scene


def _check_format(scene: Any, source: str) -> None:
    """Raises a ValueError unless `scene` is a dict of format "ikseed-scene-1"."""
    if not isinstance(scene, dict) or scene.get("format") != SCENE_FORMAT:
        found = scene.get("format") if isinstance(scene, dict) else type(scene).__name__
        raise ValueError(f'{source}: format: {found!r} is not "{SCENE_FORMAT}"')


def _check_scene(scene: Any, source: str = "<scene>") -> None:
    """Raises a ValueError naming the field at fault unless `scene` is an "ikseed-scene-1" scene."""
    _check_format(scene, source)
    bodies = scene.get("bodies")
    steps = scene.get("steps")
    if not isinstance(bodies, list) or not isinstance(steps, list):
        raise ValueError(f"{source}: a scene needs the lists 'bodies' and 'steps'")
    for i, body in enumerate(bodies):
        where = f"{source}: bodies[{i}]"
        if not isinstance(body, dict) or not isinstance(body.get("name"), str):
            raise ValueError(f"{where}: a body needs a 'name'")
        where = f"{where} ('{body['name']}')"
        if body.get("kind") not in ("link", "object"):
            raise ValueError(f"{where}: kind: {body.get('kind')!r} is neither 'link' nor 'object'")
        vertices = _array(body.get("vertices"), (-1, 3), np.float64, f"{where}: vertices")
        triangles = _array(body.get("triangles"), (-1, 3), np.int64, f"{where}: triangles")
        if triangles.size and (triangles.min() < 0 or triangles.max() >= len(vertices)):
            raise ValueError(f"{where}: triangles: an index is out of range ({len(vertices)} vertices)")
        _array(body.get("color"), (3,), np.float64, f"{where}: color")
    for k, step in enumerate(steps):
        where = f"{source}: steps[{k}]"
        if not isinstance(step, dict) or not isinstance(step.get("name"), str):
            raise ValueError(f"{where}: a step needs a 'name'")
        where = f"{where} ('{step['name']}')"
        poses = step.get("poses")
        if step.get("seeded") and poses is None:
            raise ValueError(f"{where}: a seeded step needs its 'poses'")
        if poses is not None:
            _array(poses, (len(bodies), 7), np.float64, f"{where}: poses (one per body)")
        for j, frame in enumerate(step.get("frames") or []):
            at = f"{where}: frames[{j}]"
            if not isinstance(frame, dict) or not isinstance(frame.get("name"), str):
                raise ValueError(f"{at}: a frame needs a 'name'")
            if frame.get("kind") not in ("target", "hand"):
                raise ValueError(f"{at}: kind: {frame.get('kind')!r} is neither 'target' nor 'hand'")
            _array(frame.get("position"), (3,), np.float64, f"{at}: position")
            _array(frame.get("wxyz"), (4,), np.float64, f"{at}: wxyz")


def _array(value: Any, shape: Tuple[int, ...], dtype: Any, what: str) -> np.ndarray:
    """`value` as a finite array of `shape` (-1: any length; an empty list fits (0, 3))."""
    try:
        a = np.asarray(value if value is not None else [], dtype=dtype)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: not an array of numbers") from None
    if a.size == 0 and shape[0] == -1:
        a = a.reshape(0, *shape[1:])
    if a.ndim != len(shape) or any(want not in (-1, got) for want, got in zip(shape, a.shape)):
        dims = ["n" if s == -1 else str(s) for s in shape]
        expected = f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"
        raise ValueError(f"{what}: expected shape {expected}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: not finite")
    return a


def _node(name: str) -> str:
    """A body or frame name as one level of a viser scene-tree name ('/' separates levels)."""
    return name.replace("/", "_").strip() or "_"


def _unique(name: str, used: set) -> str:
    """`name`, or `name_2`, `name_3`, ... when it is taken; records it in `used`."""
    candidate, n = name, 1
    while candidate in used:
        n += 1
        candidate = f"{name}_{n}"
    used.add(candidate)
    return candidate


def _markdown(text: str) -> str:
    """`text` with markdown's active characters escaped."""
    return "".join("\\" + c if c in "\\`*_[]<>#|~" else c for c in text)


def _rotation(wxyz: np.ndarray) -> np.ndarray:
    """The rotation matrix of a quaternion (normalised)."""
    w, x, y, z = wxyz / (np.linalg.norm(wxyz) or 1.0)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _rgb(color: Sequence[float]) -> Tuple[int, int, int]:
    """A colour of floats in 0..1 as 8-bit channels."""
    r, g, b = (int(round(min(1.0, max(0.0, float(c))) * 255)) for c in color)
    return r, g, b


class SceneView:
    """A scene on a viser server: its bodies, its steps' frames, the step slider.

    `bodies` are the scene nodes of the bodies in scene order (a mesh, or an empty frame for a
    body without triangles); `frames[k]` the nodes of step k's target and hand frames, under the
    group `groups[k]` (visible only while step k is shown); `slider` the step slider (None for a
    scene without steps), `info` the markdown panel; `step` the step shown and `shown_state[k]`
    the seeded step whose poses step k shows (None: no step is seeded). `set_step(k)` shows step
    k, as moving the slider does: a seeded step puts every body at its pose; a via-point without
    a seed keeps the robot at the nearest earlier seeded step (else the first seeded one) and
    highlights its targets; with no seeded step at all the bodies are hidden.
    """

    def __init__(self, server: "viser.ViserServer", scene: Dict[str, Any]) -> None:
        """Adds a checked `scene` to `server` and shows its first seeded step (`add_scene` checks)."""
        self.server = server
        self.scene = scene
        self._lock = threading.Lock()
        bodies: List[Dict[str, Any]] = scene["bodies"]
        steps: List[Dict[str, Any]] = scene["steps"]
        self._poses: List[Optional[np.ndarray]] = [
            np.asarray(s["poses"], dtype=np.float64).reshape(len(bodies), 7) if s.get("seeded") else None
            for s in steps
        ]
        self.shown_state: List[Optional[int]] = [self._state_of(k) for k in range(len(steps))]
        initial = next((k for k, p in enumerate(self._poses) if p is not None), 0)

        self.bodies = self._add_bodies(bodies, self._poses[initial] if steps else None)
        self.groups, self.frames = self._add_frames(steps)
        self._add_trajectories(steps)
        points = self._points(bodies, self._poses[initial] if steps else None, steps)
        self._add_floor_and_camera(points)

        robot, scenario = scene.get("robot", "?"), scene.get("scenario", "?")
        server.gui.add_markdown(f"**{_markdown(str(scenario))}** on **{_markdown(str(robot))}**")
        self.slider: Optional["viser.GuiSliderHandle[int]"] = None
        if steps:
            self.slider = server.gui.add_slider(
                "step", min=0, max=len(steps) - 1, step=1, initial_value=initial,
                hint="the scenario's steps, in order",
            )
        self.info = server.gui.add_markdown("")
        self.step = -1
        if self.slider is not None:  # a browser may move it as soon as it exists: after `info`
            self.slider.on_update(lambda event: self._show(int(event.target.value)))
        self._show(initial)

    def _state_of(self, k: int) -> Optional[int]:
        """The seeded step whose poses step k shows: k itself, the nearest earlier, the first."""
        for j in list(range(k, -1, -1)) + list(range(k + 1, len(self._poses))):
            if self._poses[j] is not None:
                return j
        return None

    def _add_bodies(self, bodies: List[Dict[str, Any]], poses: Optional[np.ndarray]) -> List[Any]:
        """Every body once: links under /robot, objects under /environment."""
        handles = []
        used: set = set()
        for i, body in enumerate(bodies):
            group = "/robot" if body["kind"] == "link" else "/environment"
            name = _unique(f"{group}/{_node(body['name'])}", used)
            vertices = np.asarray(body["vertices"], dtype=np.float32).reshape(-1, 3)
            triangles = np.asarray(body["triangles"] or [], dtype=np.uint32).reshape(-1, 3)
            pose = poses[i] if poses is not None else np.array([0.0, 0, 0, 1, 0, 0, 0])
            placement = dict(position=tuple(pose[:3]), wxyz=tuple(pose[3:]), visible=poses is not None)
            if len(triangles):
                handle = self.server.scene.add_mesh_simple(
                    name, vertices, triangles, color=_rgb(body["color"]), flat_shading=True, **placement
                )
            else:
                handle = self.server.scene.add_frame(name, show_axes=False, **placement)
            handles.append(handle)
        return handles

    def _add_frames(self, steps: List[Dict[str, Any]]) -> Tuple[List[Any], List[List[Any]]]:
        """Each step's target and hand frames with their labels, in a group per step."""
        groups, frames = [], []
        for k, step in enumerate(steps):
            via = not step.get("seeded")
            groups.append(self.server.scene.add_frame(f"/steps/{k}", show_axes=False, visible=False))
            used: set = set()
            handles = []
            for frame in step.get("frames") or []:
                kind = frame["kind"]
                name = _unique(f"/steps/{k}/{kind}/{_node(frame['name'])}", used)
                highlight = via and kind == "target"
                handles.append(self.server.scene.add_frame(
                    name,
                    axes_length=VIA_AXES_LENGTH if highlight else AXES_LENGTH,
                    axes_radius=AXES_RADIUS,
                    origin_color=VIA_ORIGIN_COLOR if highlight else ORIGIN_COLOR[kind],
                    position=tuple(float(v) for v in frame["position"]),
                    wxyz=tuple(float(v) for v in frame["wxyz"]),
                ))
                text = f"{frame['name']} (via-point)" if highlight else frame["name"]
                self.server.scene.add_label(f"{name}/label", text, font_screen_scale=0.8)
            frames.append(handles)
        return groups, frames

    def _add_trajectories(self, steps: List[Dict[str, Any]]) -> None:
        """For every target name with two or more steps, its positions step by step as a polyline."""
        paths: Dict[str, List[List[float]]] = {}
        for step in steps:
            for frame in step.get("frames") or []:
                if frame["kind"] == "target":
                    paths.setdefault(frame["name"], []).append([float(v) for v in frame["position"]])
        used: set = set()
        for i, (name, points) in enumerate(paths.items()):
            if len(points) < 2:
                continue
            p = np.asarray(points, dtype=np.float32)
            self.server.scene.add_line_segments(
                _unique(f"/trajectory/{_node(name)}", used),
                points=np.stack([p[:-1], p[1:]], axis=1),
                colors=TRAJECTORY_COLORS[i % len(TRAJECTORY_COLORS)],
                thickness=TRAJECTORY_THICKNESS,
            )

    @staticmethod
    def _points(
        bodies: List[Dict[str, Any]], poses: Optional[np.ndarray], steps: List[Dict[str, Any]]
    ) -> np.ndarray:
        """The world points the camera frames: the bodies' vertices as shown first, every frame."""
        points = [np.zeros((0, 3))]
        if poses is not None:
            for body, pose in zip(bodies, poses):
                v = np.asarray(body["vertices"], dtype=np.float64).reshape(-1, 3)
                points.append(v @ _rotation(pose[3:]).T + pose[:3])
        for step in steps:
            for frame in step.get("frames") or []:
                points.append(np.asarray(frame["position"], dtype=np.float64).reshape(1, 3))
        return np.concatenate(points)

    def _add_floor_and_camera(self, points: np.ndarray) -> None:
        """A grid on z = 0 under the scene, and a camera above it, front right, looking at its middle."""
        extent = float(np.abs(points[:, :2]).max()) if len(points) else 0.0
        size = 2.0 * math.ceil(extent) + 2.0
        self.server.scene.add_grid(
            "/floor", width=size, height=size, plane="xy", cell_size=0.1, section_size=1.0
        )
        if len(points):
            low, high = points.min(axis=0), points.max(axis=0)
            center = (low + high) / 2
            radius = max(0.5, float(np.linalg.norm(high - low)) / 2)
        else:
            center, radius = np.array([0.0, 0.0, 0.5]), 1.0
        direction = np.array([1.0, -1.0, 0.9]) / math.sqrt(2.81)
        self.server.initial_camera.look_at = tuple(center)
        self.server.initial_camera.position = tuple(center + 2.0 * radius * direction)

    def set_step(self, index: int) -> None:
        """Shows step `index` (0-based, in the scene's order), moving the slider with it."""
        steps = self.scene["steps"]
        if not 0 <= index < len(steps):
            raise IndexError(f"step {index} is out of range (the scene has {len(steps)} steps)")
        if self.slider is not None and self.slider.value != index:
            self.slider.value = index  # its callback shows the step
        else:
            self._show(index)

    def _show(self, index: int) -> None:
        """Puts the bodies, the frames and the panel's text at step `index`."""
        with self._lock:
            steps = self.scene["steps"]
            if not steps:
                self.info.content = "_the scene has no steps_"
                return
            step = steps[index]
            state = self.shown_state[index]
            with self.server.atomic():
                poses = self._poses[state] if state is not None else None
                for i, handle in enumerate(self.bodies):
                    if poses is not None:
                        handle.position = tuple(poses[i, :3])
                        handle.wxyz = tuple(poses[i, 3:])
                    handle.visible = poses is not None
                for k, group in enumerate(self.groups):
                    group.visible = k == index
            self.step = index
            title = f"{index + 1}/{len(steps)}: {_markdown(step['name'])}"
            lines = [f"**{title}** (scenario step {step.get('step', index)})"]
            if step.get("label"):
                lines.append(_markdown(str(step["label"])))
            if not step.get("seeded"):
                if state is None:
                    lines.append("_a via-point without a seed; no step has one: the robot is hidden_")
                else:
                    shown = _markdown(steps[state]["name"])
                    lines.append(f"_a via-point without a seed: the robot shows the seed of {shown}; "
                                 "its targets are the large frames_")
            self.info.content = "\n\n".join(lines)


def add_scene(server: "viser.ViserServer", scene: Dict[str, Any]) -> SceneView:
    """Adds a scene (a dict of format "ikseed-scene-1") to a viser server of your own.

    Every body once (links as /robot/<link>, objects as /environment/<object>), every step's
    target and hand frames (/steps/<k>/...) with labels, the targets' trajectories
    (/trajectory/<target>), a grid on z = 0, the initial camera; in the GUI the scenario's name,
    the step slider and the step's name and label. Shows the first seeded step. Raises a
    ValueError naming the field at fault for a scene that does not fit the format.
    """
    _check_scene(scene)
    return SceneView(server, scene)


def show_scene(
    scene: Dict[str, Any], *, host: str = "127.0.0.1", port: int = 8080, block: bool = True
) -> "viser.ViserServer":
    """Serves a scene on a new viser server at http://host:port and returns the server.

    viser takes the next free port when `port` is taken (0: any free port; `server.get_port()`
    says which). With `block` it prints the URL and serves until Ctrl-C, then stops the server
    and returns it; without, it returns the running server at once (`server.stop()` ends it).
    """
    viser = _viser()
    _check_scene(scene)
    server = viser.ViserServer(host=host, port=port, label="ikseed", verbose=False)
    try:
        SceneView(server, scene)
    except BaseException:
        server.stop()
        raise
    if not block:
        return server
    print(
        f"ikseed.viz: {scene.get('scenario', '?')} on {scene.get('robot', '?')} at "
        f"http://{host}:{server.get_port()} (Ctrl-C stops)",
        flush=True,
    )
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return server


def show(
    seeds: Any,
    scenario: Optional[PathLike] = None,
    *,
    mesh_path: Sequence[PathLike] = (),
    host: str = "127.0.0.1",
    port: int = 8080,
    block: bool = True,
) -> "viser.ViserServer":
    """Serves the view of a seeds.json: `show_scene(load_scene(seeds, scenario, mesh_path), ...)`."""
    return show_scene(load_scene(seeds, scenario, mesh_path), host=host, port=port, block=block)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """`python -m ikseed.viz SEEDS_JSON`: serves the view until Ctrl-C (then 0); 2 on an error."""
    parser = argparse.ArgumentParser(
        prog="python -m ikseed.viz",
        description=(
            "Serve an interactive 3D view of the seeds of `ikseed seed` in the browser: the robot "
            "at every step of the scenario (a slider), the environment, the target and hand "
            "frames and the targets' trajectories. Needs viser: pip install 'ikseed[viz]'."
        ),
        epilog="example: python -m ikseed.viz out/front-grasp/seeds.json  (then open the URL it prints)",
    )
    parser.add_argument("seeds", metavar="SEEDS_JSON", help="a seeds.json written by `ikseed seed`")
    parser.add_argument(
        "--scenario", metavar="FILE",
        help="the scenario file (default: the one the seeds.json records in scenario_file)",
    )
    parser.add_argument(
        "--mesh-path", metavar="DIR", action="append", default=[],
        help="a folder for the robot's package:// meshes (repeatable)",
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="the address to serve on [default: %(default)s]"
    )
    parser.add_argument(
        "--port", type=int, default=8080,
        help="the port [default: %(default)s; the next free one when it is taken]",
    )
    args = parser.parse_args(argv)
    try:
        scene = load_scene(args.seeds, args.scenario, args.mesh_path)
        show_scene(scene, host=args.host, port=args.port, block=True)
    except (OSError, ValueError, RuntimeError, ImportError, Error) as e:
        print(f"ikseed.viz: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # while the scene is being made
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
