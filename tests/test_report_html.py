"""report.html opens from disk in a real browser (headless Chromium): the video plays, the figures load.

Chromium comes from Debian (scripts/setup.sh installs it when run as root); without it the browser test
skips and says so. The page's own content is checked without a browser too.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.bench.timeline import timeline_figure, wait_intervals

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--autoplay-policy=no-user-gesture-required", "--virtual-time-budget=8000"]

#: Appended to a copy of the page: reports what the browser made of it into <pre id="probe">.
PROBE = """<pre id="probe">pending</pre><script>
window.addEventListener('load', () => {
  const v = document.querySelector('video'); const out = document.getElementById('probe');
  const imgs = [...document.images].map(i => ({src: i.src.slice(0, 22), ok: i.complete && i.naturalWidth > 0}));
  const report = extra => { out.textContent = JSON.stringify(Object.assign({imgs}, extra)); };
  if (!v) { report({video: null}); return; }
  v.addEventListener('error', () => report({video: {error: v.error && v.error.code}}));
  v.addEventListener('timeupdate', () => {
    if (v.currentTime > 0.3) report({video: {readyState: v.readyState, currentTime: v.currentTime}});
  });
  v.play().catch(e => report({video: {error: String(e)}}));
});
</script>"""


def _h264(path: Path, frames: int = 45, size=(96, 64), fps: int = 15) -> Path:
    """A short H.264 MP4 (what the project's video writer makes), a bar sweeping across."""
    av = pytest.importorskip("av", reason="PyAV writes the H.264 test video")
    with av.open(str(path), "w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height, stream.pix_fmt = size[0], size[1], "yuv420p"
        for i in range(frames):
            img = np.zeros((size[1], size[0], 3), np.uint8)
            img[:, (3 * i) % size[0]] = 255
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def _timeline() -> dict:
    return {"policy": "pace", "seed": 0, "cost": 4.0,
            "actions": [{"actor": "robot", "action": "sort_red", "start": -1.0, "end": 4.0, "kind": "sort"},
                        {"actor": "human", "action": "rail_placing", "start": 0.0, "end": 6.0, "kind": "human"},
                        {"actor": "robot", "action": "prepare_A1", "start": 4.0, "end": 7.0, "kind": "prepare"},
                        {"actor": "joint", "action": "co_transport", "id": "A1", "start": 7.0, "end": 9.0,
                         "kind": "joint"}],
            "events": [{"time": 4.0, "event": "decision 1"}, {"time": 6.0, "event": "human reached A1"},
                       {"time": 7.0, "event": "robot prepared A1"}, {"time": 7.0, "event": "joint action A1 starts"}],
            "phases": {"time": [0.0, 3.0, 6.0, 9.0], "action": ["rail_placing"] * 3 + ["co_transport"],
                       "estimate": [0.0, 0.4, 0.9, 1.0], "true": [0.0, 0.5, 1.0, 1.0]}}


def _report(out: Path) -> Path:
    report = Report(out, "Test suite", intro="A report with one table, two figures and a video.")
    report.section("Numbers")
    report.table(Table("t", "A table", ["policy", "cost"], [["pace", 1.5], ["explicit", 2.25]], reading="pace wins."))
    plt = matplotlib_agg()
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [1, 0])
    report.figure("line", fig, "A line.")
    report.figure("timeline_pace", timeline_figure(plt, _timeline()), "A timeline.")
    (out / "video").mkdir(parents=True, exist_ok=True)
    _h264(out / "video" / "clip.mp4")
    report.section("Evaluation video")
    report.text("[video/clip.mp4](video/clip.mp4): a sweeping bar.")
    report.write()
    return report.write_html({"suite": "test", "versions": {"numpy": np.__version__}})


def test_waits_are_read_from_the_events():
    assert wait_intervals(_timeline()["events"]) == [("human", "A1", 6.0, 7.0)]  # the robot came just in time


def test_page_is_self_contained(tmp_path):
    page = _report(tmp_path / "suite")
    html = page.read_text()
    assert page.name == "report.html" and (page.parent / "report.md").is_file()
    assert html.count('src="data:image/png;base64,') == 2 and 'src="figures/' not in html
    assert 'src="data:video/mp4;base64,' in html and "autoplay" in html
    assert "<table>" in html and "<td>explicit</td>" in html and "<h2>Manifest</h2>" in html
    assert re.search(r'"suite": "test"', html.replace("&quot;", '"'))


def _chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        if path := shutil.which(name):
            return path
    pytest.skip("chromium is not installed: scripts/setup.sh installs it when run as root "
                "(apt-get install chromium); the page's content is still checked by test_page_is_self_contained")


def test_page_plays_its_video_and_shows_its_figures_in_headless_chromium(tmp_path):
    browser = _chromium()
    page = _report(tmp_path / "suite")
    probe = page.with_name("probe.html")
    probe.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    with tempfile.TemporaryDirectory(prefix="pace-twin-chromium-") as profile:
        proc = subprocess.run([browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom",
                               probe.as_uri()], capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="probe">([^<]*)</pre>', proc.stdout)
    assert found, f"chromium printed no page (rc {proc.returncode}): {proc.stderr[-2000:]}"
    result = json.loads(found.group(1).replace("&quot;", '"'))
    assert len(result["imgs"]) == 2 and all(i["ok"] for i in result["imgs"]), result
    video = result["video"]
    assert video and "error" not in video, f"the video did not play: {video}"
    assert video["readyState"] >= 2 and video["currentTime"] > 0.3
