"""Render a report page in headless Chromium: a PNG screenshot and the browser's console messages.

Used to look at a report the way a reader does, and by the tests to prove the
page renders without console errors.  Chromium runs with a fresh temporary
profile, no network services (``--disable-background-networking`` and
friends), and logging to stderr; console messages appear there as
``…:CONSOLE:…`` lines and are returned.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .._files import atomic_write_bytes
from ..errors import ExternalToolError

__all__ = ["Screenshot", "find_chromium", "screenshot"]

_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


@dataclass(frozen=True, kw_only=True, slots=True)
class Screenshot:
    """The outcome of :func:`screenshot`.

    Attributes
    ----------
    png : Path
        The screenshot.
    console : tuple of str
        Console messages the page produced (errors, warnings, logs); empty for a clean page.
    log : str
        Chromium's whole stderr (for diagnosis).
    """

    png: Path
    console: tuple[str, ...]
    log: str


def find_chromium() -> str | None:
    """Path of a Chromium executable on PATH (or None)."""
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(html: str | os.PathLike[str], png: str | os.PathLike[str], *, width: int = 1280,
               height: int = 2400, timeout_s: float = 90.0, executable: str | None = None) -> Screenshot:
    """Open a local HTML file in headless Chromium and save a screenshot.

    Parameters
    ----------
    html : path
        The page (a local file).
    png : path
        Where to write the screenshot.
    width, height : int
        Window size in CSS pixels.
    timeout_s : float
        Give up after this long.
    executable : str, optional
        The browser; default: the first of chromium, chromium-browser, google-chrome on PATH.

    Raises
    ------
    ExternalToolError
        No browser, a timeout, or no screenshot written.
    """
    exe = executable or find_chromium()
    if exe is None:
        raise ExternalToolError("chromium was not found on PATH (Debian package 'chromium')")
    page = Path(html).resolve()
    if not page.is_file():
        raise ExternalToolError(f"{page}: no such page")
    out = Path(png).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pilotmodel-chromium-") as profile:
        shot = Path(profile) / "shot.png"
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
               "--hide-scrollbars", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
               f"--window-size={int(width)},{int(height)}", f"--screenshot={shot}", page.as_uri()]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            raise ExternalToolError(f"chromium did not finish within {timeout_s:g} s on {page}") from None
        except OSError as exc:
            raise ExternalToolError(f"cannot start {exe}: {exc.strerror or exc}") from None
        if not shot.is_file() or shot.stat().st_size == 0:
            last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
            raise ExternalToolError(f"chromium wrote no screenshot of {page}: {last[:200]}")
        atomic_write_bytes(out, shot.read_bytes())
    console = tuple(line for line in proc.stderr.splitlines() if ":CONSOLE" in line)
    return Screenshot(png=out, console=console, log=proc.stderr)
