"""report.html as a person sees it (issue 15): a real ``ilc-experiment`` run (offline, planar2,
2 iterations) writes the report; headless Chromium (Debian's ``chromium``, installed here by the
session fixture when absent and the user is root) renders it offline to a screenshot and to its
DOM. Checked: the page is not blank, the iteration table is drawn and holds the summary's
figures, the motion animation is decoded and drawn, and nothing points outside the file.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

CHROMIUM = Path("/usr/bin/chromium")
WINDOW = (1280, 2200)


@pytest.fixture(scope="session")
def chromium() -> Path:
    """Debian's chromium; installed with apt-get when missing and we are root, else skip."""
    if CHROMIUM.is_file():
        return CHROMIUM
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        pytest.skip(f"{CHROMIUM} is missing and cannot be installed here (needs root and "
                    "apt-get): apt-get install chromium")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for cmd in (["apt-get", "update", "-qq"],
                ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"]):
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:]
            pytest.skip(f"installing chromium failed ({' '.join(cmd)}): {tail}")
    assert CHROMIUM.is_file(), "apt-get installed chromium but /usr/bin/chromium is missing"
    return CHROMIUM


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browser_report")
    proc = subprocess.run([sys.executable, "-m", "ilc_experiment.experiment", "--mode", "offline",
                           "--scenario", "planar2_payload", "--iterations", "2", "--out", str(out),
                           "--video-size", "320x240"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / "report.html").is_file() and (out / "filmstrip.png").is_file()
    return out


def _browser(chromium: Path, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp / "profile"
    profile.mkdir(exist_ok=True)
    cmd = [str(chromium), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}",
           f"--window-size={WINDOW[0]},{WINDOW[1]}", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _screenshot(chromium: Path, tmp: Path, page: Path) -> np.ndarray:
    shot = tmp / f"{page.stem}.png"
    _browser(chromium, tmp, f"--screenshot={shot}", page.as_uri())
    return np.asarray(Image.open(shot).convert("RGB"), dtype=np.int16)


class _Page(HTMLParser):
    """Cell texts of table#iterations, and every src/href of the page."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.links: list[str] = []
        self._in_table = False
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.links += [v for k, v in attrs if k in ("src", "href") and v is not None]
        if tag == "table" and a.get("id") == "iterations":
            self._in_table = True
        elif self._in_table and tag == "tr":
            self.rows.append([])
        elif self._in_table and tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "table":
            self._in_table = False
        elif tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _near(img: np.ndarray, rgb: tuple[int, int, int], tol: int) -> int:
    return int(np.sum(np.all(np.abs(img - np.array(rgb)) <= tol, axis=-1)))


def test_report_renders_in_chromium_with_table_and_motion(chromium, report_dir, tmp_path):
    page = report_dir / "report.html"
    html = page.read_text()
    # self-contained: every source and link is inline (a data: URI or an anchor)
    parsed = _Page()
    parsed.feed(html)
    assert parsed.links and all(v.startswith(("data:", "#")) for v in parsed.links), [
        v[:40] for v in parsed.links if not v.startswith(("data:", "#"))]
    assert not re.search(r"url\(\s*['\"]?(?!data:)", html)

    img = _screenshot(chromium, tmp_path, page)
    assert img.shape[:2] == (WINDOW[1], WINDOW[0])
    non_white = np.mean(np.any(img < 235, axis=-1))
    assert img.std() > 20 and non_white > 0.05, (img.std(), non_white)
    # the table is drawn: compared with the same page without it, the header colour (#e8eef6)
    # covers a table header row more, and the red cells of torque ratios > 1 are there
    without = tmp_path / "without_table.html"
    without.write_text(re.sub(r"<table id='iterations'>.*?</table>", "", html, flags=re.S))
    bare = _screenshot(chromium, tmp_path, without)
    header = _near(img, (232, 238, 246), 2) - _near(bare, (232, 238, 246), 2)
    assert header > 600 * 15, header
    assert _near(img, (248, 208, 208), 2) > 1000 > 10 * _near(bare, (248, 208, 208), 2)
    # the animation is decoded and drawn: the sky of the rendered views and the torque bars
    assert _near(img, (46, 160, 67), 40) > 200  # green bars (lossy WebP: near the colour)
    assert _near(img, (214, 39, 40), 40) > 50  # red bars: saturated frames of the filmstrip

    dom = _browser(chromium, tmp_path, "--dump-dom", page.as_uri()).stdout
    shown = _Page()
    shown.feed(dom)
    summary = json.loads((report_dir / "summary.json").read_text())
    head, *rows = shown.rows
    assert head[:2] == ["iter", "T [s]"]
    assert len(rows) == len(summary["iterations"]) + 1 and rows[-1][0] == "oracle"
    for row, rec in zip(rows, summary["iterations"]):
        assert row[0] == str(rec["iteration"])
        assert row[1] == f"{rec['duration_s']:.4f}"
        assert row[4] == f"{rec['max_torque_ratio']:.3f}"
    assert rows[-1][1] == f"{summary['oracle']['duration_s']:.4f}"
    assert 'id="motion"' in dom and 'id="filmstrip"' in dom and "image/webp" in dom
