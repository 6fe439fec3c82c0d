"""The report in a real browser: Debian's chromium, headless (issue 14, item 5).

:func:`probe` opens a copy of a page with a small script put first in its ``<head>``: it records every error
event (a script error, an image or resource that failed to load) and every ``console.error``/``console.warn``,
and at the load event writes, into the DOM, which images decoded and at what size. Chromium's ``--dump-dom``
then prints that DOM. :func:`screenshot` draws the whole page to a PNG.

As a command: ``python tests/browser.py REPORT.html OUT.png`` writes the screenshot of a report (128 colours).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = """<script>
window.__problems = [];
window.addEventListener('error', e => __problems.push('error: ' + (e.message || (e.target && e.target.tagName) || '?')),
                        true);
for (const level of ['error', 'warn']) {
  const original = console[level];
  console[level] = (...args) => { __problems.push(level + ': ' + args.join(' ')); original.apply(console, args); };
}
window.addEventListener('load', () => {
  const out = document.createElement('pre');
  out.id = '__probe';
  out.textContent = JSON.stringify({
    images: [...document.images].map(i => ({alt: i.alt, ok: i.complete && i.naturalWidth > 0,
                                             width: i.naturalWidth, height: i.naturalHeight})),
    height: document.documentElement.scrollHeight, problems: __problems});
  document.body.appendChild(out);
});
</script>"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--virtual-time-budget=10000"]


def chromium() -> str | None:
    """The chromium executable, if installed."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def probe(page: Path, width: int = 1200) -> dict:
    """Images (alt, loaded, size), page height and problems (errors, console errors) of ``page`` in chromium."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / page.name
        copy.write_text(page.read_text().replace("<head>", "<head>" + PROBE, 1))
        dom = subprocess.run([chromium(), *FLAGS, f"--window-size={width},900", "--dump-dom", copy.as_uri()],
                             capture_output=True, text=True, timeout=120, check=True).stdout
    found = re.search(r'<pre id="__probe">(.*?)</pre>', dom, re.S)
    if found is None:
        raise AssertionError("the page never fired its load event")
    return json.loads(found[1].replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))


def screenshot(page: Path, out: Path, width: int = 1200) -> Path:
    """The whole of ``page``, ``width`` pixels wide, as a PNG."""
    height = probe(page, width)["height"]
    subprocess.run([chromium(), *FLAGS, f"--window-size={width},{height}", f"--screenshot={out.resolve()}",
                    page.resolve().as_uri()], capture_output=True, timeout=120, check=True)
    return out


def _main(page: Path, out: Path) -> None:
    """The screenshot for the docs: quantised to 128 colours (a quarter of the bytes, the same look)."""
    from PIL import Image

    with Image.open(screenshot(page, out)) as im:
        small = im.convert("RGB").quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    small.save(out, optimize=True)
    print(f"{out}: {small.width}x{small.height}")


if __name__ == "__main__":
    _main(Path(sys.argv[1]), Path(sys.argv[2]))
