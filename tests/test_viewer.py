"""Browser playback: loopback-only viewer, self-contained HTML, rendered by headless Chromium."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from browser import DevToolsPage, run
from matplotlib.image import imread

from coop_pin.app.cli import main
from coop_pin.app.viewer.playback import decimate, export_html
from coop_pin.app.viewer.server import start_server, wait_for_urls
from coop_pin.errors import ViewerError

pytestmark = pytest.mark.plumbing  # the shell and the docs: run by make test (CI)


def listening_addresses(pid: int) -> list[str]:
    """Local addresses of the TCP sockets in LISTEN state owned by process `pid` (/proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except FileNotFoundError:  # closed between the listing and the read: not a socket now
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    addresses = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A = LISTEN
                addresses.append(fields[1])
    return addresses


def decode(address: str) -> str:
    host, port = address.split(":")
    if len(host) == 8:
        return ".".join(str(int(host[i : i + 2], 16)) for i in (6, 4, 2, 0)) + f":{int(port, 16)}"
    return f"[{host}]:{int(port, 16)}"


def test_the_viewer_listens_on_loopback_only():
    server = start_server()
    try:
        time.sleep(0.3)
        addresses = [decode(a) for a in listening_addresses(server.process.pid)]
        assert len(addresses) == 2, addresses  # zmq and http/websocket
        assert all(a.startswith("127.0.0.1:") for a in addresses), addresses
        assert server.web_url.startswith("http://127.0.0.1:")
    finally:
        server.stop()


def test_play_command_live_viewer_is_loopback_only(paper_run):
    command = [sys.executable, "-m", "coop_pin", "play", str(paper_run), "--seconds", "20"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert line.startswith("viewer: http://127.0.0.1:"), line
        children = Path(f"/proc/{process.pid}/task/{process.pid}/children").read_text().split()
        addresses = [decode(a) for child in children for a in listening_addresses(int(child))]
        assert addresses and all(a.startswith("127.0.0.1:") for a in addresses), addresses
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_the_viewer_server_ends_with_the_command_that_started_it(paper_run):
    """A `play` ended by a signal (no atexit handlers run) leaves no server behind."""
    command = [sys.executable, "-m", "coop_pin", "play", str(paper_run), "--seconds", "60"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().startswith("viewer: http://127.0.0.1:")
        children = Path(f"/proc/{process.pid}/task/{process.pid}/children").read_text().split()
        assert len(children) == 1, children
        server = Path(f"/proc/{children[0]}")
    finally:
        process.kill()
        process.wait(timeout=10)
    deadline = time.monotonic() + 10
    while server.exists() and "Z" not in (server / "stat").read_text().split()[2]:
        assert time.monotonic() < deadline, "the meshcat server outlived its command"
        time.sleep(0.1)


def test_decimation_is_at_most_60_frames_per_second():
    frames = decimate(np.arange(0, 6.0005, 1e-3))
    assert frames.fps <= 60.0 and frames.fps > 50.0
    assert frames.indices[-1] == 6000


@pytest.mark.parametrize("fps", [30.0, 24.0, 7.0])
def test_decimation_keeps_the_rate_asked_for_and_the_nearest_samples(fps):
    """30 fps from a 1 ms log is 30 fps (strides of 33 and 34), not the 29.4 of one stride."""
    t = np.arange(0, 8.0005, 1e-3)
    frames = decimate(t, fps)
    assert frames.fps == pytest.approx(fps, rel=1e-3) and frames.fps <= fps * (1 + 1e-12)
    grid = np.arange(frames.indices.size) / fps
    assert np.abs(frames.times - grid).max() <= 0.5e-3 + 1e-12  # each the nearest sample
    assert np.all(np.diff(frames.indices) > 0) and frames.indices[-1] == t.size - 1


def test_a_log_sparser_than_the_frame_rate_gives_each_sample_once():
    t = np.arange(0, 2.0001, 0.05)  # 20 samples a second, asked for 30
    frames = decimate(t, 30.0)
    assert np.array_equal(frames.indices, np.arange(t.size))


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert (
        main(["run", "paper", "--duration", "8", "--out", str(out), "--no-plots", "--quiet"]) == 0
    )
    return out


def screenshot(html: Path, budget_ms: int, tmp: Path, fragment: str = "") -> np.ndarray:
    png = tmp / f"shot_{budget_ms}_{len(list(tmp.glob('shot_*')))}.png"
    run(html.resolve().as_uri() + fragment, budget_ms, tmp, f"--screenshot={png}")
    return imread(png)[..., :3]


def test_exported_paper_playback_renders_in_chromium(paper_run, tmp_path):
    html = tmp_path / "paper.html"
    export = export_html(paper_run, html)
    assert export.size_bytes < 2e6  # the limit for the paper's 8 s playback
    assert export.frames == 241 and export.fps == pytest.approx(30.0, rel=1e-12)  # 8 s at 30
    page = html.read_text()
    assert re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page) is None  # nothing fetched
    early, late = screenshot(html, 500, tmp_path), screenshot(html, 3000, tmp_path)
    # Drawn, not blank: the robots' greys and the bar/arrow colours, not only the background.
    for image in (early, late):
        colours = np.unique((image * 31).astype(int).reshape(-1, 3), axis=0)
        assert len(colours) > 50
        saturated_red = (image[..., 0] > 0.6) & (image[..., 1] < 0.35) & (image[..., 2] < 0.35)
        assert saturated_red.sum() > 30  # the force arrows
    assert np.abs(early - late).mean() > 1e-3  # two virtual times, two pictures


def test_cli_play_html_plot_scenes_robots(paper_run, tmp_path, capsys):
    assert main(["play", str(paper_run), "--html", str(tmp_path / "p.html")]) == 0
    assert "opens with no server" in capsys.readouterr().out
    assert main(["plot", str(paper_run)]) == 0
    assert (paper_run / "fig1_object.png").is_file()
    assert main(["scenes"]) == 0 and "paper" in capsys.readouterr().out
    assert main(["robots"]) == 0
    names = capsys.readouterr().out.split()
    assert "panda" in names and "ur5" in names


def test_cli_check_reports_and_fails_with_one_line(tmp_path, capsys):
    assert main(["check", "paper"]) == 0
    out = capsys.readouterr().out
    assert "desired path 0-4 s (81 samples)" in out and "(37) l = 30 >=" in out
    assert (
        "literal lambda_d1 = lambda_d2 = 40 [cos; sin]: residual" in out and "INCONSISTENT" in out
    )
    broken = tmp_path / "broken.toml"
    broken.write_text(
        'name = "broken"\n[object]\nurdf = "bar"\nroot_joint = "planar"\n'
        '[[robots]]\nname = "r1"\nurdf = "planar_3r"\ngrasp_frame = "wrist"\n'
        '[[grasps]]\nrobot = "r1"\nobject_frame = "grasp_1"\n'
    )
    assert main(["check", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin: error: frame 'wrist' not found in ")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert main(["play", str(tmp_path)]) == 2
    assert "is not a run folder" in capsys.readouterr().err


def test_panda_pair_playback_renders_in_chromium(tmp_path):
    out = tmp_path / "panda"
    assert (
        main(["run", "panda_pair", "--duration", "1.0", "--out", str(out), "--no-plots", "--quiet"])
        == 0
    )
    html = tmp_path / "panda.html"
    export = export_html(out, html)
    assert export.frames == 31  # every 34th of 1001 samples (<= 30 fps), and the last
    assert export.meshes == 12  # 10 Panda meshes, stored once for both arms; the box, a sphere
    early = screenshot(html, 500, tmp_path, "#t=0.1")  # held at 0.1 s: one frame rendered
    white = (early[:, :768].min(axis=2) > 0.85).sum()  # the Pandas' white shells
    assert white > 2000
    late = screenshot(html, 500, tmp_path, "#t=0.9")  # the arms and the box have moved
    assert np.abs(early[:, :768] - late[:, :768]).mean() > 1e-4


def _children(pid: int) -> set[int]:
    """The live child processes of `pid` (every thread's list, from /proc)."""
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found |= {int(c) for c in (task / "children").read_text().split()}
    return {c for c in found if "Z" not in Path(f"/proc/{c}/stat").read_text().split()[2]}


def _gone(pid: int, within: float) -> bool:
    """Whether process `pid` ends (or is a zombie) within `within` seconds."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        stat = Path(f"/proc/{pid}/stat")
        if not stat.exists() or stat.read_text().split()[2] == "Z":
            return True
        time.sleep(0.05)
    return False


def test_a_server_that_prints_no_url_in_time_is_ended_and_reported():
    before = _children(os.getpid())
    start = time.monotonic()
    with pytest.raises(ViewerError, match=r"printed no URL within 0.01 s and was ended"):
        start_server(timeout=0.01)  # a Python process cannot even import in 10 ms
    assert time.monotonic() - start < 5.0
    assert _children(os.getpid()) == before  # the server was killed and reaped


def test_waiting_for_the_urls_ends_at_the_timeout_or_the_exit():
    hanging = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                               stdout=subprocess.PIPE)  # fmt: skip
    try:
        start = time.monotonic()
        with pytest.raises(ViewerError, match="printed no URL within 0.5 s"):
            wait_for_urls(hanging, 0.5)
        assert 0.5 <= time.monotonic() - start < 3.0
    finally:
        hanging.kill()
        hanging.wait()
    failing = subprocess.Popen(
        [sys.executable, "-c", "raise SystemExit(3)"], stdout=subprocess.PIPE
    )
    with pytest.raises(
        ViewerError, match="the meshcat server exited with code 3 before it listened"
    ):
        wait_for_urls(failing, 10.0)


def test_the_server_ends_when_its_parent_dies_while_it_starts():
    """The parent is killed while it waits for the URLs (here: it never reads them)."""
    parent = subprocess.Popen(
        [sys.executable, "-c",
         "import time\n"
         "import coop_pin.app.viewer.server as server\n"
         "def wait(process, timeout, errors=None):\n"
         "    print(process.pid, flush=True)\n"
         "    time.sleep(120)\n"
         "server.wait_for_urls = wait\n"
         "server.start_server()\n"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        server = int(parent.stdout.readline())
        assert not _gone(server, 0.5)  # it runs while its parent waits
    finally:
        parent.kill()
        parent.wait()
    assert _gone(server, 5.0), "the meshcat server outlived the process that was starting it"


READY = "document.body && document.body.dataset.ready === '1'"
LOCAL = ("file:", "data:", "blob:", "about:")


@pytest.fixture(scope="module")
def paper_html(paper_run, tmp_path_factory):
    html = tmp_path_factory.mktemp("page") / "paper.html"
    export_html(paper_run, html)
    return html


def test_the_page_plots_every_series_and_seeks_where_clicked_or_dragged(paper_html, tmp_path):
    page = DevToolsPage(tmp_path)
    try:
        page.open(paper_html.resolve().as_uri() + "#t=1", READY)
        # e_x, e_y; theta_z; per robot f_d_x, f_d_y (dashed), f_x, f_y (solid)
        counts = page.evaluate(
            "[...document.querySelectorAll('svg.panel')].map(p => p.querySelectorAll("
            "'path.series').length)"
        )
        assert counts == [2, 1, 4, 4]
        dashed = page.evaluate(
            "[...document.querySelectorAll('path.series')].filter(p => "
            "p.getAttribute('stroke-dasharray') !== 'none').map(p => p.dataset.label)"
        )
        assert dashed == ["f_d_x", "f_d_y", "f_d_x", "f_d_y"]
        lengths = page.evaluate(
            "[...document.querySelectorAll('path.series')].map(p => p.getTotalLength())"
        )
        assert min(lengths) > 400  # drawn across the plot (512 px wide), not empty
        assert page.evaluate("document.getElementById('readout').textContent").startswith(
            "t = 1.00 s   |p - p_d| = "
        )
        box = page.evaluate(
            "(() => { const r = document.querySelectorAll('svg.panel')[2].getBoundingClientRect();"
            " return [r.left, r.top, r.width, r.height]; })()"
        )
        left, width = box[0] + 46, box[2] - 54  # the plot area inside the margins
        for fraction in (0.75, 0.25):
            page.click(left + fraction * width, box[1] + 0.5 * box[3])
            time.sleep(0.3)  # a few animation frames: the page holds the time (it was paused)
            cursors = page.evaluate(
                "[...document.querySelectorAll('line.cursor')].map(c => [c.dataset.t, "
                "parseFloat(c.getAttribute('x1'))])"
            )
            t = float(cursors[0][0])
            assert abs(t - fraction * 8.0) < 0.02, (fraction, t)
            assert all(abs(x - (46 + fraction * width)) < 1.0 for _, x in cursors)
            readout = page.evaluate("document.getElementById('readout').textContent")
            assert abs(float(readout.split()[2]) - t) <= 0.0051, (readout, t)
        middle = box[1] + 0.5 * box[3]
        page.drag((left + 0.25 * width, middle), (left + 0.6 * width, middle))
        time.sleep(0.3)
        dragged = float(page.evaluate("document.querySelector('line.cursor').dataset.t"))
        assert abs(dragged - 0.6 * 8.0) < 0.02, dragged  # the animation follows the drag
        assert page.requests[0] == paper_html.resolve().as_uri()  # the page itself, then
        assert all(url.startswith(LOCAL) for url in page.requests), page.requests
    finally:
        page.close()


def settled(page: DevToolsPage, expression: str, timeout: float = 30.0):
    """The value of `expression` once it reads the same twice, 0.3 s apart."""
    deadline, last = time.monotonic() + timeout, None
    while True:
        time.sleep(0.3)
        value = page.evaluate(expression)
        if value == last:
            return value
        assert time.monotonic() < deadline, f"{expression} does not settle: {value}"
        last = value


def test_the_cursor_follows_the_animation_between_two_virtual_times(paper_html, tmp_path):
    """2 s of virtual time later the cursor is 2 s further.

    Headless Chromium runs no animation frame while virtual time advances; once the budget is
    spent the clock is held and the frames run: the cursor is read when it has settled.
    """
    page = DevToolsPage(tmp_path)
    cursor = (
        "[...document.querySelectorAll('line.cursor')].map(c => [c.dataset.t, "
        "parseFloat(c.getAttribute('x1'))]).concat([document.getElementById('readout')"
        ".textContent])"
    )
    try:
        page.open(paper_html.resolve().as_uri(), READY)
        page.advance(100)  # virtual time from here on
        times = []
        for _ in range(3):  # the first interval includes the switch to virtual time
            *cursors, readout = settled(page, cursor)
            assert len(cursors) == 4 and len({tuple(c) for c in cursors}) == 1  # together
            t, x = float(cursors[0][0]), cursors[0][1]
            assert abs(float(readout.split()[2]) - t) <= 0.0051, (readout, t)
            times.append((t, x))
            page.advance(2000)
    finally:
        page.close()
    _, (t1, x1), (t2, x2) = times
    assert abs((t2 - t1) % 8.0 - 2.0) < 0.05, times  # it plays at 1x (in an 8 s loop)
    if t2 > t1:  # not wrapped: the cursor moved right by 2 s of the time axis
        width = x1 - 46 if t1 > 0 else None
        assert x2 > x1 and (width is None or abs((x2 - x1) / 2.0 - width / t1) < 1.0)


def test_the_desired_ghosts_are_visible_and_toggled(paper_html, tmp_path):
    """At t = 0 the paper's robots start 0.05 rad off q_d and the bar 42 mm off its desired pose."""
    with_ghosts = screenshot(paper_html, 1500, tmp_path, "#t=0")
    without = screenshot(paper_html, 1500, tmp_path, "#t=0&ghosts=0")
    view = np.s_[:, :768]  # the 3D view (the plots are the same)
    changed = np.abs(with_ghosts[view] - without[view]).max(axis=2) > 0.05
    assert changed.sum() > 2000, changed.sum()
    assert np.abs(with_ghosts[:, 800:] - without[:, 800:]).max() < 0.02
    # the ghosts are tinted: robot1 red, robot2 blue, the bar's green where they differ
    tint = with_ghosts[view][changed] - without[view][changed]
    assert (tint[:, 0] > 0.05).sum() > 100 and (tint[:, 2] > 0.05).sum() > 100
    assert (tint[:, 1] > tint[:, 0] + 0.05).sum() > 100


def test_two_robots_of_one_urdf_store_its_meshes_once():
    from coop_pin.app.viewer.meshes import pack_visuals
    from coop_pin.scene import build_scene
    from coop_pin.scene.builtin import panda_pair_scene

    scene = build_scene(panda_pair_scene())
    meshes, instances = pack_visuals(scene.visual_model, ["left", "right"])
    files = {obj.meshPath for obj in scene.visual_model.geometryObjects if obj.meshPath}
    panda = [m for m in meshes if m.key.split("@")[0] in files]
    assert len(panda) == 10  # link0-7, hand, finger: both arms, and both fingers, share them
    assert len({m.key for m in meshes}) == len(meshes) == 12  # with the box and one sphere size
    assert len(instances) == len(scene.visual_model.geometryObjects) == 25
    owners = [i.owner for i in instances]
    assert owners.count("left") == owners.count("right") == 11 and owners.count("object") == 3
    left = {i.name.split("/")[1]: i.mesh for i in instances if i.owner == "left"}
    right = {i.name.split("/")[1]: i.mesh for i in instances if i.owner == "right"}
    assert left == right and left["panda_leftfinger_0"] == left["panda_rightfinger_0"]


def test_quantized_positions_decode_within_their_step():
    """A part's uint16 positions, read as the page reads them, are within span / 65535 / 2."""
    import base64
    import zlib

    import trimesh

    from coop_pin.app.viewer.meshes import _quantized_part

    mesh = trimesh.creation.icosphere(3, radius=0.137)
    mesh.apply_translation([0.3, -0.2, 1.1])
    part = _quantized_part(mesh, None)
    encoded = part["position"]
    raw = zlib.decompress(base64.b64decode(encoded["data"]))
    q = np.frombuffer(raw, dtype="<u2").reshape(encoded["shape"])
    decoded = np.asarray(part["low"]) + np.asarray(part["span"]) * q / 65535.0
    step = np.asarray(part["span"]) / 65535.0
    assert np.all(np.abs(decoded - mesh.vertices) <= 0.5 * step + 1e-12)
    faces = np.frombuffer(zlib.decompress(base64.b64decode(part["index"]["data"])), "<u2")
    assert np.array_equal(faces.reshape(-1, 3), mesh.faces)


class RecordingWindow:
    """A meshcat window that keeps the path and kind of each command instead of sending it."""

    def __init__(self):
        self.commands = []

    def send(self, command):
        self.commands.append((type(command).__name__, command.path.lower()))


def test_the_live_viewer_draws_ghosts_and_both_arrows_per_robot(paper_run):
    import meshcat

    from coop_pin.app.viewer.live import LivePlayback
    from coop_pin.app.viewer.playback import scene_of_run

    scene, arrays, _ = scene_of_run(paper_run)
    window = RecordingWindow()
    LivePlayback(scene, arrays, meshcat.Visualizer(window=window))
    objects = [path for kind, path in window.commands if kind == "SetObject"]
    for robot in ("robot1", "robot2"):
        ghost = [p for p in objects if p.startswith(f"/meshcat/coop_pin/desired_{robot}/")]
        assert len(ghost) == 6 and all(f"/{robot}/" in p for p in ghost), ghost  # its 6 visuals
        for arrow in ("forces", "forces_d"):
            for part in ("shaft", "head"):
                assert f"/meshcat/coop_pin/{arrow}/{robot}/{part}" in objects
    window.commands.clear()
    LivePlayback(scene, arrays, meshcat.Visualizer(window=window)).draw(0)
    moved = {path for kind, path in window.commands if kind == "SetTransform"}
    assert {p for p in moved if p.startswith("/meshcat/coop_pin/desired_robot1/")}


EXAMPLE_SCENES = sorted(
    str(p) for p in (Path(__file__).parent.parent / "examples" / "scenes").glob("*.toml")
)


@pytest.mark.parametrize(
    "name",
    ["paper", "panda_pair", "three_arms"]
    + [pytest.param(path, marks=pytest.mark.slow) for path in EXAMPLE_SCENES],
)
def test_every_builtin_scene_plays_8_s_under_5_mb(name, tmp_path):
    out = tmp_path / Path(name).stem
    assert main(["run", name, "--duration", "8", "--out", str(out), "--no-plots", "--quiet"]) == 0
    export = export_html(out, tmp_path / f"{Path(name).stem}.html")
    assert export.size_bytes < (2e6 if name == "paper" else 5e6), export.size_bytes
    page = (tmp_path / f"{Path(name).stem}.html").read_text()
    data = json.loads(re.search(r'id="coop-pin-data"[^>]*>(.*?)</script>', page, re.S).group(1))
    assert len(data["meshes"]) == export.meshes
    assert len({m["key"] for m in data["meshes"]}) == export.meshes  # each stored once


def test_the_timeline_draws_the_desired_postures_and_the_forces_on_the_object(paper_run):
    """Ghost placements are the kinematics at q_d; arrows are minus the logged wrenches."""
    import pinocchio as pin

    from coop_pin.app.viewer.frames import frames_of
    from coop_pin.app.viewer.playback import scene_of_run
    from coop_pin.app.viewer.timeline import orientation_error, panels, timeline

    scene, arrays, _ = scene_of_run(paper_run)
    frames = frames_of(scene, arrays)
    drawn = timeline(scene, arrays, frames)
    k, i = 3, int(frames.indices[3])
    q = np.concatenate([arrays["robot1.q_d"][i], arrays["robot2.q_d"][i], np.zeros(4)])
    yaw = 2.0 * np.arctan2(arrays["object.pose_d"][i, 5], arrays["object.pose_d"][i, 6])
    q[6:] = [*arrays["object.pose_d"][i, :2], np.cos(yaw), np.sin(yaw)]
    data, geometry = scene.model.createData(), scene.visual_model.createData()
    pin.forwardKinematics(scene.model, data, q)
    pin.updateGeometryPlacements(scene.model, data, scene.visual_model, geometry)
    expected = np.array([pin.SE3ToXYZQUAT(m) for m in geometry.oMg])
    assert np.allclose(drawn.placements_d[k], expected, atol=1e-12)
    assert not np.allclose(drawn.placements_d[0], drawn.placements[0], atol=1e-3)  # 0.05 rad off
    assert np.array_equal(drawn.forces[:, 1], -arrays["robot2.wrench"][frames.indices, :3])
    assert np.array_equal(drawn.forces_d[:, 0], -arrays["robot1.wrench_d"][frames.indices, :3])
    # planar: the orientation error is the yaw error about z (wrapped), the other axes zero
    pose, pose_d = arrays["object.pose"][frames.indices], arrays["object.pose_d"][frames.indices]
    error = orientation_error(pose, pose_d)
    yaws = [2.0 * np.arctan2(p[:, 5], p[:, 6]) for p in (pose, pose_d)]
    assert np.allclose(error[:, 2], np.angle(np.exp(1j * (yaws[0] - yaws[1]))), atol=1e-9)
    assert np.allclose(error[:, :2], 0.0, atol=1e-12)
    plotted = panels(scene, arrays, frames)[1].series[0].values
    assert np.allclose(plotted, np.degrees(error[:, 2]))


def test_cli_play_html_takes_a_frame_rate_and_reports_the_size(paper_run, tmp_path, capsys):
    html = tmp_path / "p.html"
    assert main(["play", str(paper_run), "--html", str(html), "--fps", "10"]) == 0
    out = capsys.readouterr().out
    size = html.stat().st_size / 1e6
    assert f"({size:.2f} MB, 81 frames at 10 fps, 7 distinct meshes; opens with no server)" in out
    assert main(["play", str(paper_run), "--html", str(html), "--fps", "0"]) == 2
    err = capsys.readouterr().err
    assert "argument --fps: must be > 0 and <= 60 [1/s], got 0.0" in err and err.count("\n") == 1
