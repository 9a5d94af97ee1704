"""ikseed.viz, the 3D view of seeds on viser: the scene nodes and the step slider on a synthetic
scene, the checks of load_scene and the command line, the page rendered by a headless Chromium,
and the whole way from `ikseed seed` to the view of the bundled front grasp."""

import base64
import re
import importlib.util
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request
import zlib
from pathlib import Path

import numpy as np
import pytest

import ikseed
import ikseed.viz as viz
from conftest import REPO, run_cli

needs_viser = pytest.mark.skipif(
    importlib.util.find_spec("viser") is None, reason="viser is not installed (pip install 'ikseed[viz]')"
)

GREEN = [0.1, 0.8, 0.2]  # a body colour of the synthetic scenes


def box(size, color, name, kind):
    """A body: a box of `size` (x, y, z) with its bottom face's centre at the origin."""
    sx, sy, sz = size[0] / 2, size[1] / 2, size[2]
    vertices = [[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (0.0, sz)]
    # Vertex i has x = bit 2, y = bit 1, z = bit 0; counter-clockwise seen from outside.
    triangles = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                 [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return {"name": name, "kind": kind, "color": color, "vertices": vertices, "triangles": triangles}


def frame(name, kind, position, wxyz=(1.0, 0.0, 0.0, 0.0)):
    return {"name": name, "kind": kind, "position": list(position), "wxyz": list(wxyz)}


# Quarter turn about z: (w, x, y, z).
QZ = [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]


def synthetic_scene():
    """Two links (a base and a forearm) and a table; three steps, the middle one a via-point."""
    table = [0.8, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    return {
        "format": "ikseed-scene-1",
        "robot": "boxbot",
        "scenario": "synthetic",
        "bodies": [
            box((0.3, 0.3, 0.6), GREEN, "base_link", "link"),
            box((0.1, 0.1, 0.4), [0.9, 0.1, 0.1], "r_forearm_link", "link"),
            box((0.5, 0.8, 0.4), [0.55, 0.35, 0.2], "table", "object"),
        ],
        "steps": [
            {"name": "pre-grasp", "step": 0, "seeded": True, "label": "fitness 1.5e-2; goodness 1.5e-2",
             "poses": [[0, 0, 0, 1, 0, 0, 0], [0.2, -0.3, 0.6, *QZ], table],
             "frames": [frame("target right", "target", (0.5, -0.3, 0.8)),
                        frame("hand right", "hand", (0.5, -0.3, 0.81))]},
            {"name": "lift", "step": 1, "seeded": False, "label": "", "poses": None,
             "frames": [frame("target right", "target", (0.55, -0.3, 0.9))]},
            {"name": "grasp", "step": 2, "seeded": True, "label": "fitness 3.481e-5; goodness 3.481e-5",
             "poses": [[0.1, 0, 0, 1, 0, 0, 0], [0.3, -0.2, 0.7, 1, 0, 0, 0], table],
             "frames": [frame("target right", "target", (0.6, -0.2, 0.75)),
                        frame("hand right", "hand", (0.6, -0.2, 0.75))]},
        ],
    }


@pytest.fixture()
def servers():
    """The viser servers a test starts, stopped after it."""
    started = []
    yield started
    for s in started:
        s.stop()


def show(servers, scene):
    """`show_scene` on a free port, without blocking."""
    s = viz.show_scene(scene, port=0, block=False)
    servers.append(s)
    return s


def bare_server(servers):
    """A viser server of one's own on a free port, for `add_scene`."""
    import viser

    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    servers.append(s)
    return s


@needs_viser
def test_show_scene_adds_the_nodes(servers):
    scene = synthetic_scene()
    s = show(servers, scene)
    assert s.get_port() > 0
    for name in ["/robot/base_link", "/robot/r_forearm_link", "/environment/table", "/floor",
                 "/steps/0/target/target right", "/steps/0/target/target right/label",
                 "/steps/0/hand/hand right", "/steps/1/target/target right", "/steps/2/hand/hand right",
                 "/trajectory/target right"]:
        assert s.scene.get_handle_by_name(name) is not None, name
    # The first seeded step is shown: its poses, its frames alone.
    forearm = s.scene.get_handle_by_name("/robot/r_forearm_link")
    np.testing.assert_allclose(forearm.position, [0.2, -0.3, 0.6])
    np.testing.assert_allclose(forearm.wxyz, QZ)
    assert [s.scene.get_handle_by_name(f"/steps/{k}").visible for k in range(3)] == [True, False, False]
    # The via-point's target is highlighted: larger axes, an orange origin, "(via-point)".
    via = s.scene.get_handle_by_name("/steps/1/target/target right")
    assert via.axes_length == viz.VIA_AXES_LENGTH > viz.AXES_LENGTH and via.origin_color == viz.VIA_ORIGIN_COLOR
    assert s.scene.get_handle_by_name("/steps/1/target/target right/label").text == "target right (via-point)"
    assert s.scene.get_handle_by_name("/steps/0/target/target right").axes_length == viz.AXES_LENGTH


@needs_viser
def test_the_slider_moves_the_links(servers):
    scene = synthetic_scene()
    view = viz.add_scene(bare_server(servers), scene)
    assert view.slider is not None and (view.slider.min, view.slider.max, view.slider.value) == (0, 2, 0)
    base, forearm, table = view.bodies
    assert "1/3: pre-grasp" in view.info.content and "1.5e-2" in view.info.content

    view.slider.value = 2  # as a browser moving the slider: its callback shows the step
    assert view.step == 2
    for handle, pose in zip(view.bodies, scene["steps"][2]["poses"]):
        np.testing.assert_allclose(handle.position, pose[:3])
        np.testing.assert_allclose(handle.wxyz, pose[3:])
    assert [g.visible for g in view.groups] == [False, False, True]
    assert "3/3: grasp" in view.info.content and "3.481e-5" in view.info.content

    # The via-point keeps the robot at the earlier seeded step and highlights its target.
    view.set_step(1)
    assert view.slider.value == 1 and view.shown_state == [0, 0, 2]
    np.testing.assert_allclose(forearm.position, [0.2, -0.3, 0.6])
    np.testing.assert_allclose(base.position, [0, 0, 0])
    assert [g.visible for g in view.groups] == [False, True, False]
    assert "without a seed" in view.info.content and "pre-grasp" in view.info.content
    assert all(b.visible for b in view.bodies)
    with pytest.raises(IndexError, match="out of range"):
        view.set_step(3)


@needs_viser
def test_degenerate_scenes(servers):
    scene = synthetic_scene()
    show(servers, {**scene, "bodies": [], "steps": []})
    # A body without triangles, a scene whose only step has no seed, a single step.
    empty = {**box((1, 1, 1), GREEN, "ghost", "link"), "vertices": [], "triangles": []}
    s = show(servers, {**scene, "bodies": [empty], "steps": [{**scene["steps"][1], "frames": []}]})
    assert s.scene.get_handle_by_name("/robot/ghost").visible is False
    one = {**scene, "steps": [scene["steps"][2]]}
    view = viz.add_scene(bare_server(servers), one)
    assert view.slider is not None and view.slider.max == 0 and view.step == 0
    # Names with a '/' stay one level; names that collide are made unique.
    twins = {**scene, "bodies": [box((1, 1, 1), GREEN, "a/b", "link"), box((1, 1, 1), GREEN, "a_b", "link")],
             "steps": [{**scene["steps"][0], "poses": scene["steps"][0]["poses"][:2]}]}
    s = show(servers, twins)
    assert s.scene.get_handle_by_name("/robot/a_b") is not None
    assert s.scene.get_handle_by_name("/robot/a_b_2") is not None


@needs_viser
def test_bad_scenes_are_refused(servers):
    scene = synthetic_scene()
    bad_index = json.loads(json.dumps(scene))
    bad_index["bodies"][0]["triangles"][0] = [0, 1, 8]
    bad_poses = json.loads(json.dumps(scene))
    bad_poses["steps"][0]["poses"] = bad_poses["steps"][0]["poses"][:2]
    for bad, message in [({**scene, "format": "ikseed-scene-0"}, "format"),
                         (bad_index, r"bodies\[0\] \('base_link'\): triangles: an index is out of range"),
                         (bad_poses, r"steps\[0\] \('pre-grasp'\): poses \(one per body\): "
                                     r"expected shape \(3, 7\)")]:
        with pytest.raises(ValueError, match=message):
            show(servers, bad)


def test_load_scene(tmp_path, monkeypatch):
    seeds = tmp_path / "seeds.json"
    seeds.write_text("{}")
    calls = []

    def scene(seeds_path, scenario_path, mesh_path, seeds_text):
        calls.append((seeds_path, scenario_path, mesh_path, seeds_text))
        return json.dumps(document)

    monkeypatch.setattr(ikseed._ikseed, "scene", scene)
    document = synthetic_scene()
    assert viz.load_scene(seeds, mesh_path=[tmp_path]) == document
    assert viz.load_scene(seeds, scenario=Path("sc.toml")) == document
    assert calls == [(str(seeds), None, [str(tmp_path)], None), (str(seeds), "sc.toml", [], None)]
    document = {**synthetic_scene(), "format": "ikseed-seeds-1"}
    with pytest.raises(ValueError, match="format: 'ikseed-seeds-1' is not \"ikseed-scene-1\""):
        viz.load_scene(seeds)
    with pytest.raises(FileNotFoundError, match="no such file"):
        viz.load_scene(tmp_path / "missing.json")
    with pytest.raises(TypeError, match=r"a seeds.json or an ikseed.Seeds, got int"):
        viz.load_scene(42)


def test_main_errors(tmp_path):
    package_root = str(Path(ikseed.__file__).parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([package_root, os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-m", "ikseed.viz", str(tmp_path / "missing.json")],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 2 and "missing.json: no such file" in r.stderr and "Traceback" not in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-m", "ikseed.viz", "--help"], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "--mesh-path DIR" in r.stdout and "--scenario FILE" in r.stdout
    assert viz.main([str(tmp_path / "missing.json")]) == 2


def test_main_reports_a_bad_seeds_file(tmp_path, monkeypatch, capsys):
    def scene(seeds_path, scenario_path, mesh_path, seeds_text):
        raise ikseed.SeedError(f"{seeds_path}: not JSON: expected value at line 1 column 1")

    monkeypatch.setattr(ikseed._ikseed, "scene", scene)
    seeds = tmp_path / "seeds.json"
    seeds.write_text("not json")
    assert viz.main([str(seeds)]) == 2
    assert "ikseed.viz: " in capsys.readouterr().err


# --- the page in a headless Chromium --------------------------------------------------------


def decode_png(data):
    """An 8-bit RGB or RGBA PNG as an array (height, width, 3): Pillow's, else `decode_png_zlib`."""
    try:
        from PIL import Image
    except ImportError:
        return decode_png_zlib(data)
    import io

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def decode_png_zlib(data):
    """A small PNG decoder (8-bit RGB or RGBA, not interlaced) on zlib alone."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, [], None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
    width, height, depth, color_type, _, _, interlace = header
    assert depth == 8 and color_type in (2, 6) and interlace == 0, f"unsupported PNG {header}"
    bpp = 3 if color_type == 2 else 4
    raw = zlib.decompress(b"".join(idat))
    stride = width * bpp
    out = bytearray(height * stride)
    prev = bytearray(stride)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if kind == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 255
        elif kind == 2:
            line = bytearray((a + b) & 255 for a, b in zip(line, prev))
        elif kind == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif kind == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b, c = prev[i], prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out[y * stride:(y + 1) * stride] = line
        prev = line
    return np.frombuffer(bytes(out), dtype=np.uint8).reshape(height, width, bpp)[:, :, :3]


class DevTools:
    """The Chrome DevTools protocol on one page, over websockets (a dependency of viser)."""

    def __init__(self, url, deadline):
        from websockets.sync.client import connect

        self.deadline = deadline
        self.ws = connect(url, max_size=None, open_timeout=max(1.0, deadline - time.monotonic()))
        self.next_id = 0

    def call(self, method, **params):
        """The result of one command; a TimeoutError past the deadline."""
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv(timeout=max(1.0, self.deadline - time.monotonic())))
            if reply.get("id") == self.next_id:
                assert "error" not in reply, f"{method}: {reply['error']}"
                return reply["result"]

    def close(self):
        self.ws.close()


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no Chromium (apt-get install chromium): the browser test skips")


def is_arm_colour(image):
    """The pixels of the right arm's blue (ikseed::view::ARM_COLORS), as lit: blue well above red."""
    r, g, b = (image[:, :, i].astype(np.int32) for i in range(3))
    return (b > 90) & (b > 1.4 * r) & (b > 1.1 * g)


# --- the whole way: ikseed seed, the native scene, the view -----------------------------------


@pytest.fixture(scope="module")
def front_grasp(cli, cache_dir, tmp_path_factory):
    """The outputs of `ikseed seed` on the bundled front grasp (3 generations)."""
    out = tmp_path_factory.mktemp("front-grasp")
    run_cli(cli, "seed", "--scenario", "data/scenarios/front-grasp.toml", "--out", out,
            "--generations", 3, "--map-cache", cache_dir, "--quiet")
    return out


@needs_viser
def test_front_grasp_end_to_end(front_grasp, monkeypatch, servers):
    monkeypatch.chdir(REPO)  # seeds.json records the scenario's path relative to the repository
    scene = viz.load_scene(front_grasp / "seeds.json")
    assert scene["format"] == "ikseed-scene-1" and scene["robot"] == "seednoid" and scene["scenario"] == "front-grasp"
    assert [s["name"] for s in scene["steps"]] == ["pre-grasp", "grasp"]
    assert all(s["seeded"] and len(s["poses"]) == len(scene["bodies"]) for s in scene["steps"])
    assert any(b["kind"] == "link" and b["triangles"] for b in scene["bodies"])
    # The same scene from an ikseed.Seeds and an ikseed.Scenario.
    seeds = ikseed.Seeds.load(front_grasp / "seeds.json")
    scenario = ikseed.Scenario.load(REPO / "data" / "scenarios" / "front-grasp.toml")
    assert viz.load_scene(seeds, scenario) == scene
    s = show(servers, scene)
    assert s.scene.get_handle_by_name("/robot") is not None
    assert s.scene.get_handle_by_name("/steps/1") is not None


def test_the_pictures_of_python_are_the_command_lines(front_grasp, monkeypatch):
    monkeypatch.chdir(REPO)
    seeds = str(front_grasp / "seeds.json")
    assert ikseed._ikseed.scene(seeds, format="svg") == (front_grasp / "poses.svg").read_text()
    assert ikseed._ikseed.scene(seeds, format="glb") == (front_grasp / "scene.glb").read_bytes()
    with pytest.raises(ikseed.SeedError, match="scenario"):
        ikseed._ikseed.scene(seeds, REPO / "data" / "scenarios" / "pouring.toml")
    with pytest.raises(ValueError, match="format"):
        ikseed._ikseed.scene(seeds, format="png")


def test_poses_svg_renders_in_chromium(front_grasp, tmp_path):
    """A headless Chromium draws poses.svg: a picture, not a blank page, with the arm's blue."""
    browser = chromium()
    svg = front_grasp / "poses.svg"
    width, height = (int(float(x)) for x in
                     re.search(r'width="([0-9.]+)" height="([0-9.]+)"', svg.read_text()).groups())
    png = tmp_path / "poses.png"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", f"--screenshot={png}",
                    f"--window-size={width},{height}", "--hide-scrollbars", svg.as_uri()],
                   capture_output=True, timeout=60, check=True, cwd=tmp_path)
    image = decode_png(png.read_bytes())
    assert image.shape[:2] == (height, width)
    not_white = (image.astype(np.int32).sum(axis=2) < 3 * 245).mean()
    assert not_white > 0.2, f"only {not_white:.1%} of the picture is drawn"
    r, g, b = (image[:, :, i].astype(np.int32) for i in range(3))
    blue = ((b > 1.3 * r) & (b > 1.15 * g) & (b > 120)).mean()  # the right arm (ikseed::view::ARM_COLORS)
    assert blue > 0.005, f"the right arm's blue covers {blue:.2%}"


@needs_viser
def test_the_page_shows_the_robot(front_grasp, monkeypatch, servers, tmp_path):
    """A headless Chromium (software WebGL) loads the view of front grasp's seeds; the screenshot
    shows the robot (the right arm's blue).

    It waits on the DevTools protocol for the GUI's text (the websocket's scene has arrived),
    then takes screenshots until the arm's colour covers enough of the picture: the first
    frame waits for the environment map, whose prefiltering takes SwiftShader about 10 s of CPU.
    About 10-20 s in all on two cores; it gives up after 45 s."""
    browser = chromium()
    monkeypatch.chdir(REPO)
    s = show(servers, viz.load_scene(front_grasp / "seeds.json"))
    url = f"http://127.0.0.1:{s.get_port()}/"
    profile = tempfile.mkdtemp(prefix="ikseed-viz-chromium-")
    proc = subprocess.Popen(
        [browser, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--window-size=800,600", "--hide-scrollbars", "--no-first-run", "--no-default-browser-check",
         "--disable-extensions", "--disable-dev-shm-usage", "--mute-audio", "--remote-debugging-port=0",
         f"--user-data-dir={profile}", url],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    tools = None
    try:
        deadline = time.monotonic() + 45
        port_file = Path(profile) / "DevToolsActivePort"
        while not (port_file.is_file() and port_file.read_text().strip()):
            assert proc.poll() is None, f"chromium exited with status {proc.returncode}"
            assert time.monotonic() < deadline, "chromium did not open its DevTools port"
            time.sleep(0.1)
        devtools_port = int(port_file.read_text().split()[0])
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{devtools_port}/json/list", timeout=5) as f:
                pages = [t for t in json.load(f) if t.get("type") == "page" and t.get("url", "").startswith(url)]
            if pages:
                break
            assert time.monotonic() < deadline, "chromium opened no page at the view's URL"
            time.sleep(0.2)
        tools = DevTools(pages[0]["webSocketDebuggerUrl"], deadline)
        text = "document.body ? document.body.innerText : ''"
        while "pre-grasp" not in tools.call("Runtime.evaluate", expression=text)["result"].get("value", ""):
            assert time.monotonic() < deadline, "the view's GUI did not arrive over the websocket"
            time.sleep(0.2)
        while True:
            # Two animation frames: a render has run since the last message.
            tools.call("Runtime.evaluate", awaitPromise=True,
                       expression="new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            png = base64.b64decode(tools.call("Page.captureScreenshot", format="png")["data"])
            image = decode_png(png)
            body = is_arm_colour(image).mean()
            if body > 0.003 or time.monotonic() > deadline:
                break
            time.sleep(0.3)
    finally:
        if tools is not None:
            tools.close()
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
    (tmp_path / "view.png").write_bytes(png)
    background = np.all(image >= 250, axis=2).mean()
    colours = len(np.unique(image.reshape(-1, 3), axis=0))
    detail = f"(screenshot: {tmp_path / 'view.png'})"
    assert colours > 200, f"only {colours} distinct colours: blank {detail}"
    assert background < 0.95, f"{background:.1%} of the picture is white {detail}"
    assert body > 0.003, f"the right arm's blue covers {body:.2%} of the picture {detail}"
    np.testing.assert_array_equal(decode_png_zlib(png), image)
