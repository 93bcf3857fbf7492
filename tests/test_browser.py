"""A real browser renders the sign-off report: every figure loads, the page is not blank, and
the first screen holds the verdicts, the coverage and the gains with units.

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


def test_gains_and_every_figure_are_in_the_first_screens(report, tmp_path):
    """At a 1280 x 900 window the signed gains are on the first screen and every figure
    within the first three (positions measured by the page itself once loaded), and a
    screenshot of the first screen shows the gains table (dark text on the page)."""
    import matplotlib.image as mpimg

    dom = _chromium(tmp_path, "--window-size=1280,900", "--virtual-time-budget=10000",
                    "--dump-dom", (report / "report.html").as_uri()).stdout
    gains_bottom = int(re.search(r'data-gains-bottom="(\d+)"', dom).group(1))
    figures_bottom = int(re.search(r'data-figures-bottom="(\d+)"', dom).group(1))
    assert 0 < gains_bottom < 900
    assert 0 < figures_bottom < 3 * 900
    assert dom.index('id="gains-table"') < dom.index("<h2>Checks</h2>")
    shot = tmp_path / "first.png"
    _chromium(tmp_path, "--window-size=1280,900", f"--screenshot={shot}",
              (report / "report.html").as_uri())
    img = mpimg.imread(shot)[..., :3]
    top = img[: gains_bottom]
    assert np.mean(np.all(top < 0.3, axis=-1)) > 0.005  # text and the table's rules


def test_verdicts_coverage_and_gains_with_units_on_the_first_screen(report, tmp_path):
    """At 1280 x 900 the headline, both verdicts, what they cover and the gains (each with its
    unit) end within the first screen (positions measured by the page once laid out), and
    every failing row of the checks says what to change."""
    import html as _html

    dom = _chromium(tmp_path, "--window-size=1280,900", "--virtual-time-budget=10000",
                    "--dump-dom", (report / "report.html").as_uri()).stdout
    for attr in ("data-verdicts-bottom", "data-coverage-bottom", "data-gains-bottom"):
        bottom = int(re.search(attr + r'="(\d+)"', dom).group(1))
        assert 0 < bottom < 900, (attr, bottom)
    text = _html.unescape(dom)
    assert re.search(r'id="verdict-stability">pass<', text)
    assert re.search(r'id="verdict-performance">fail<', text)
    head = text[text.index('id="gains-table"'):]
    head = head[:head.index("</tr>")]
    for unit in ("[kg]", "[N·s/m]", "[N/m]", "[s⁻²]", "[s⁻¹]", "[1]", "[s]"):
        assert unit in head, unit
    assert "Gains assessed (not signed off)" in text
    failing = int(re.search(r'data-failing-rows="(\d+)"', dom).group(1))
    told = int(re.search(r'data-failing-with-remedy="(\d+)"', dom).group(1))
    assert failing >= 3 and told == failing
    # every FAIL row shows its value and its limit (never "—")
    table = text[text.index('id="checks-table"'):]
    table = table[:table.index("</table>")]
    rows = re.findall(r'<tr class="fail">(.*?)</tr>', table, flags=re.S)
    assert len(rows) == failing
    for row in rows:
        cells = [re.sub(r"<[^>]+>", "", c).strip()
                 for c in re.findall(r"<td[^>]*>(.*?)</td>", row, flags=re.S)]
        value, limit = cells[3], cells[4]
        assert value and not value.startswith("—") and limit and limit != "—", cells[:5]
