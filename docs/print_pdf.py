"""Print the single-page HTML of the book to one PDF with headless Chromium.

    python docs/print_pdf.py [BUILD_DIR]     (default docs/_build)

Reads BUILD_DIR/singlehtml/index.html (Sphinx's singlehtml builder, the same sources as the
HTML book) and writes BUILD_DIR/r50lib-book.pdf. Chromium is started once, offline (every
host other than 127.0.0.1 resolves to nothing), and given a virtual-time budget so that
MathJax has typeset every equation before the page is printed. Exits 0 and prints one line
saying how to get the PDF where no Chromium is installed.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1")


def browser() -> str | None:
    """The path of a Chromium (or Chrome) executable, or None."""
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def main(argv: list[str]) -> int:
    build = Path(argv[1] if len(argv) > 1 else "docs/_build").resolve()
    page = build / "singlehtml" / "index.html"
    pdf = build / "r50lib-book.pdf"
    exe = browser()
    if exe is None:
        print(f"No Chromium found: the HTML book is in {build / 'html'}; for its PDF, install "
              "Chromium (Debian: apt-get install chromium) and run make book again.")
        return 0
    if not page.is_file():
        print(f"{page} does not exist: build it first (make book)", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="r50lib-pdf-") as profile:
        cmd = [exe, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=60000",
               "--run-all-compositor-stages-before-draw", "--no-pdf-header-footer",
               f"--print-to-pdf={pdf}", page.as_uri()]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if done.returncode != 0 or not pdf.is_file():
        print(done.stderr[-2000:], file=sys.stderr)
        print("printing the book to PDF failed", file=sys.stderr)
        return 1
    print(f"PDF: {pdf} ({pdf.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
