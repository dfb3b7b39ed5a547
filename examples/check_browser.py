"""Renders every Meshcat animation (``rrc-drake reproduce --animate``) in headless Chromium and saves a
screenshot next to each HTML file, so anyone can look at what a browser shows (``make check-browser``).

    python examples/check_browser.py [--out OUT] [--chromium PATH] [--generate]

It reads ``OUT/animations/*.html`` (``--generate``, or no HTML there: it first runs
``rrc-drake reproduce --animate --force --out OUT``, which replaces OUT) and writes
``OUT/animations/<name>.png``, taken after 15 s of virtual time (the page has loaded and the recorded
animation has played). A screenshot fails the check if Chromium wrote no valid PNG, or the page is blank
(almost every pixel one colour: nothing was drawn). The exit status is the number of failures (0: all
rendered). Each line gives the page's size and the wall time Chromium took to load it, play it and write
the screenshot, for each attempt (the virtual-time budget makes the 15 s of animation take less).

Not part of ``make test``: it needs a Chromium (``--chromium``, ``$CHROMIUM``, or chromium on the PATH; on
Debian ``apt-get install chromium``) and a few seconds per page (the pages are at most 5 MB: decimated meshes,
30 frames per second, rrc_drake.figures.animation_meshes).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: Tries per page, each with :data:`TIMEOUT_S`.
ATTEMPTS = 2
TIMEOUT_S = 120.0
WINDOW = (1000, 700)
FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    f"--window-size={WINDOW[0]},{WINDOW[1]}",
    "--virtual-time-budget=15000",
]


def find_chromium(explicit: str | None = None) -> str | None:
    """The Chromium binary: ``explicit``, ``$CHROMIUM``, or the first of chromium, chromium-browser,
    google-chrome on the PATH (or /usr/bin/chromium)."""
    for candidate in (explicit, os.environ.get("CHROMIUM")):
        if candidate:
            return candidate
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def screenshot(
    chromium: str, html: Path, png: Path, timeout: float = TIMEOUT_S
) -> subprocess.CompletedProcess:
    """One headless Chromium run: ``html`` rendered at :data:`WINDOW`, the screenshot written to ``png``."""
    # Output goes to a file, not a pipe: Chromium's helper processes inherit the pipe and may hold it open
    # after the browser has exited, so reading a pipe to its end can hang.
    with tempfile.TemporaryDirectory(prefix="rrc-chromium-", ignore_cleanup_errors=True) as profile:
        command = [
            chromium,
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            html.resolve().as_uri(),
        ]
        log = Path(profile) / "chromium.log"
        with open(log, "w") as stream:
            done = subprocess.run(
                command, stdout=stream, stderr=subprocess.STDOUT, timeout=timeout, check=False
            )
        return subprocess.CompletedProcess(command, done.returncode, "", log.read_text(errors="replace"))


def blank_fraction(png: Path) -> float:
    """The fraction of pixels with the image's most common colour (1.0: a blank page)."""
    import matplotlib.image
    import numpy as np

    image = matplotlib.image.imread(str(png))
    pixels = np.round(255 * image[..., :3].reshape(-1, 3)).astype(np.int32)
    keys = (pixels[:, 0] << 16) | (pixels[:, 1] << 8) | pixels[:, 2]
    return float(np.bincount(keys).max() / len(keys))


def check(png: Path, max_blank: float = 0.995) -> str:
    """'' if ``png`` is a valid, non-blank screenshot, else what is wrong."""
    if not png.exists():
        return "no screenshot written"
    if png.read_bytes()[:8] != PNG_MAGIC:
        return "not a PNG"
    blank = blank_fraction(png)
    if blank > max_blank:
        return f"blank page ({100 * blank:.1f} % of the pixels one colour)"
    return ""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="the reproduce output folder")
    parser.add_argument("--chromium", help="the Chromium binary (default: $CHROMIUM or chromium on the PATH)")
    parser.add_argument(
        "--generate",
        action="store_true",
        help="run `rrc-drake reproduce --animate` first, even if HTML exists",
    )
    args = parser.parse_args(argv)
    folder = args.out / "animations"
    pages = sorted(folder.glob("*.html"))
    if args.generate or not pages:
        print(f"writing the animations: rrc-drake reproduce --animate --force --out {args.out}", flush=True)
        from rrc_drake.cli import main as cli

        status = cli(["reproduce", "--animate", "--force", "--out", str(args.out)])
        if status:
            return int(status)
        pages = sorted(folder.glob("*.html"))
    chromium = find_chromium(args.chromium)
    if chromium is None:
        print("no Chromium found: pass --chromium or set $CHROMIUM", file=sys.stderr)
        return 1
    failures = 0
    for html in pages:
        png = html.with_suffix(".png")
        png.unlink(missing_ok=True)
        problem = ""
        times = []  # every attempt's wall time: a retry is reported, not hidden
        for attempt in range(1, ATTEMPTS + 1):  # a loaded machine can stall headless Chromium: retry
            start = time.perf_counter()
            try:
                result = screenshot(chromium, html, png)
                problem = check(png)
                if problem and result.returncode:
                    last = result.stderr.strip().splitlines()[-1:]
                    problem += f" (chromium exit {result.returncode}: {last})"
            except subprocess.TimeoutExpired:
                problem = f"chromium timed out ({attempt} of {ATTEMPTS} attempts)"
            times.append(f"{time.perf_counter() - start:.1f} s" + (" (failed)" if problem else ""))
            if not problem:
                break
        failures += bool(problem)
        size = html.stat().st_size / 1e6
        status = "FAIL" if problem else "ok  "
        took = ", then ".join(times)
        print(f"{status} {html.name} ({size:.1f} MB, {took}) -> {png.name} {problem}", flush=True)
    print(f"{len(pages) - failures} of {len(pages)} animations rendered; screenshots in {folder}/")
    return failures


if __name__ == "__main__":
    sys.exit(main())
