"""Browser playback: loopback-only viewer, self-contained HTML, rendered by headless Chromium."""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from coop_pin.cli import main
from coop_pin.exceptions import ViewerError
from coop_pin.viewer.playback import decimate, export_html
from coop_pin.viewer.server import start_server, wait_for_urls

CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--hide-scrollbars", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--window-size=1280,720",
]  # fmt: skip


def chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it with apt-get)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return path


def listening_addresses(pid: int) -> list[str]:
    """Local addresses of the TCP sockets in LISTEN state owned by process `pid` (/proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        target = os.readlink(fd)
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


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["run", "paper", "--out", str(out), "--no-plots", "--quiet"]) == 0
    return out


def screenshot(html: Path, budget_ms: int, tmp: Path) -> np.ndarray:
    png = tmp / f"shot_{budget_ms}.png"
    subprocess.run(
        [
            chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={tmp / f'profile_{budget_ms}'}",
            f"--virtual-time-budget={budget_ms}", f"--screenshot={png}", html.resolve().as_uri(),
        ],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    return imread(png)[..., :3]


def test_exported_paper_playback_renders_in_chromium(paper_run, tmp_path):
    html = tmp_path / "paper.html"
    export = export_html(paper_run, html)
    assert export.size_bytes < 5e6
    assert export.frames > 300  # 6 s at ~59 fps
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
    assert export.frames == 60  # 1 s at <= 60 fps, meshes inlined
    early = screenshot(html, 300, tmp_path)
    white = (early.min(axis=2) > 0.85).sum()  # the Pandas' white shells
    assert white > 2000
    # It moves: a later frame differs. Headless Chromium does not always hold the animation to
    # its virtual clock on this 29 MB page (under load two budgets can land on one frame), so a
    # second later instant is tried; a page that does not animate differs at neither (renders of
    # one frame agree to ~4e-5 here).
    changes = []
    for budget in (1500, 2700):
        changes.append(np.abs(early - screenshot(html, budget, tmp_path)).mean())
        if changes[-1] > 1e-4:
            break
    assert max(changes) > 1e-4, changes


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
         "import coop_pin.viewer.server as server\n"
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
