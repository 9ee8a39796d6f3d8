"""Print an HTML page to PDF with headless Chromium (the browser the report's tests use).

Chromium is a program of the system, not a Python package: it is looked for as the
``CHROMIUM`` environment variable, ``chromium``, ``chromium-browser`` or ``google-chrome``.
It runs with a fresh profile and everything that would reach the network switched off, and
(as root, where its sandbox cannot start) with ``--no-sandbox``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from fingerplan.model import InputError

__all__ = ["chromium", "print_pdf", "OFFLINE_FLAGS"]

OFFLINE_FLAGS = (
    "--headless",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--hide-scrollbars",
)
"""Flags that keep a headless Chromium off the network."""

TIMEOUT = 120.0
"""Seconds a print may take."""


def chromium() -> str | None:
    """Return the Chromium (or Chrome) executable, or None when there is none."""
    for name in (os.environ.get("CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        path = name and shutil.which(name)
        if path:
            return path
    return None


def print_pdf(page, pdf) -> Path:
    """Print the HTML file ``page`` to ``pdf`` (A4, as the page's print CSS says).

    Raises
    ------
    InputError
        When no Chromium is found, or it fails or gives no PDF in time.
    """
    binary = chromium()
    if binary is None:
        raise InputError(
            "cannot print to PDF: Chromium was not found; install it (apt-get install "
            "chromium) or set CHROMIUM to its path",
            str(pdf),
        )
    page, pdf = Path(page).resolve(), Path(pdf).resolve()
    pdf.parent.mkdir(parents=True, exist_ok=True)
    sandbox = ["--no-sandbox"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
    with tempfile.TemporaryDirectory(prefix="fingerplan-chromium-") as profile:
        target = Path(profile) / "out.pdf"
        command = [
            binary,
            *OFFLINE_FLAGS,
            *sandbox,
            f"--user-data-dir={profile}",
            "--no-pdf-header-footer",
            f"--print-to-pdf={target}",
            page.as_uri(),
        ]
        try:
            run = subprocess.run(
                command, capture_output=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL
            )
        except subprocess.TimeoutExpired:
            raise InputError(f"Chromium gave no PDF in {TIMEOUT:g} s", str(pdf)) from None
        if not target.is_file() or target.stat().st_size == 0:
            tail = run.stderr.decode("utf-8", "replace").strip().splitlines()[-3:]
            raise InputError(f"Chromium printed no PDF: {' / '.join(tail)}", str(pdf))
        from fingerplan.outputs import atomic_write

        atomic_write(pdf, target.read_bytes())
    return pdf
