"""A real browser renders the sign-off report: every figure loads and the page is not blank.

Headless Chromium (Debian's ``chromium``, installed by .ci/run). Outside CI the test is
skipped when Chromium is missing; in CI a missing browser is a failure.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from hiac_design.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-quic"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed; .ci/run must install it")
        pytest.skip("chromium not installed")
    out = tmp_path_factory.mktemp("report")
    main(["signoff", "-o", str(out)])
    return out


def _chromium(tmp_path, *args) -> subprocess.CompletedProcess:
    profile = tmp_path / "profile"
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=120, check=False)


def test_every_figure_loads(report, tmp_path):
    dom = _chromium(tmp_path, "--virtual-time-budget=10000", "--dump-dom",
                    (report / "report.html").as_uri()).stdout
    total = int(re.search(r'data-images="(\d+)"', dom).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', dom).group(1))
    assert total >= 3
    assert loaded == total
    assert f"All {total} figures loaded." in dom


def test_page_is_not_blank(report, tmp_path):
    import matplotlib.image as mpimg

    shot = tmp_path / "shot.png"
    _chromium(tmp_path, "--window-size=1200,1600", f"--screenshot={shot}",
              (report / "report.html").as_uri())
    img = mpimg.imread(shot)[..., :3]
    nonwhite = np.mean(np.any(img < 0.95, axis=-1))
    assert nonwhite > 0.05
    assert img.std() > 0.05
