"""Issue 14, item 5: report.html in headless chromium: every figure loads, no error in the console."""

from __future__ import annotations

import os

import pytest
from PIL import Image

from browser import chromium, probe, screenshot
from hgrail.report.build import FIGURES

if chromium() is None:
    if os.environ.get("CI") == "true":  # .ci/run installs Debian's chromium: never skip there
        pytest.fail("chromium missing in CI: .ci/run should have installed it", pytrace=False)
    pytest.skip("chromium is not installed (apt-get install chromium)", allow_module_level=True)

from test_report import experiment  # noqa: E402, F401  (the fixture: 2 systems x 2 seeds and their report)


def test_every_figure_loads_and_the_console_is_clean(experiment):  # noqa: F811
    result = probe(experiment / "report/report.html")
    assert result["problems"] == []
    assert [i["alt"] for i in result["images"]] == list(FIGURES.values())
    assert all(i["ok"] and i["width"] > 300 and i["height"] > 200 for i in result["images"]), result["images"]


def test_the_probe_sees_a_broken_figure_and_a_console_error(experiment, tmp_path):  # noqa: F811
    page = (experiment / "report/report.html").read_text()
    broken = page.replace("base64,", "base64,AAAA", 1)  # the first figure's PNG no longer decodes
    broken = broken.replace("</body>", "<script>console.error('boom')</script></body>")
    (tmp_path / "broken.html").write_text(broken)
    result = probe(tmp_path / "broken.html")
    assert not result["images"][0]["ok"] and all(i["ok"] for i in result["images"][1:])
    assert "error: boom" in result["problems"] and any(p == "error: IMG" for p in result["problems"])


def test_screenshot(experiment, tmp_path):  # noqa: F811
    out = screenshot(experiment / "report/report.html", tmp_path / "report.png")
    with Image.open(out) as im:
        assert im.width == 1200 and im.height > 2000  # the whole page: tables and every figure
        colours = im.convert("RGB").resize((60, 200)).getcolors(maxcolors=100000)
    assert len(colours) > 50  # drawn, not blank
