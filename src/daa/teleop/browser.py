"""A station process and a headless browser on its page, for the browser test and
`daa bench teleop` (Playwright drives the system's chromium; it never downloads one)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from daa.errors import ConfigError

CHROMIUM_FLAGS = ("--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic")
"""Headless chromium as root on a closed network: no sandbox, no background connections."""


def find_chromium() -> str | None:
    """`$DAA_CHROMIUM`, else chromium on the PATH (Debian's package), else None."""
    return os.environ.get("DAA_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


def launch_chromium(playwright):
    """A headless chromium from Playwright's `sync_playwright()` object."""
    path = find_chromium()
    if path is None:
        raise ConfigError("no chromium found: install Debian's (apt-get install chromium; `make test` "
                          "does) or set DAA_CHROMIUM=/path/to/chrome")
    return playwright.chromium.launch(executable_path=path, args=list(CHROMIUM_FLAGS))


class StationProcess:
    """`daa teleop --port 0 ...` in its own process, as a user starts it; `url` is read
    from the line it prints."""

    def __init__(self, out: str | Path, *args: str):
        cmd = [sys.executable, "-m", "daa.cli", "teleop", "--out", str(out), "--port", "0", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
        line = self.proc.stdout.readline()
        found = re.search(r"open (http://\S+)", line)
        if not found:
            self.proc.kill()
            raise RuntimeError(f"daa teleop printed no URL: {line!r} {self.proc.stderr.read()[-2000:]}")
        self.url = found.group(1)

    def stop(self, timeout: float = 60) -> int:
        """SIGTERM (closes the dataset as Ctrl-C does); the exit code."""
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout)

    def stderr(self) -> str:
        return self.proc.stderr.read() if self.proc.poll() is not None else ""


def open_station_page(browser, url: str, pointer: tuple[float, float] | None = None,
                      init_script: str | None = None):
    """A page on the station, once it shows the first episode; the pointer (the gaze) is
    moved to `pointer` (normalised on the left image) when given; `init_script` runs in
    the page before its own scripts (a test's fake gamepad)."""
    page = browser.new_page(viewport={"width": 1300, "height": 820})
    if init_script:
        page.add_init_script(init_script)
    page.goto(url)
    page.wait_for_function("document.getElementById('phase').textContent === 'ready'", timeout=60_000)
    if pointer is not None:
        box = page.locator("#screen").bounding_box()
        page.mouse.move(box["x"] + pointer[0] * box["width"], box["y"] + pointer[1] * box["height"])
    return page
