"""Build the documentation site, serve it on 127.0.0.1 and render pages to PNG with headless
Chromium (Debian's ``chromium`` package, or ``$CHROMIUM``), so a person can look at them.

    python docs/screenshots.py                 # docs/screenshots/*.png
    python docs/screenshots.py --out DIR --no-build

Needs Chromium and the ``websockets`` package (the docs extra): the pages are driven through
Chromium's DevTools protocol, and each screenshot waits until its page is ready. Pages: the home
page, one API page (``jaxnav``'s reference), a notebook with its outputs and the results of a
search (material's client-side search, which builds its index from ``search/search_index.json``
in a web worker). It also checks that the search index has the API and that the home page's
navigation links to the top-level sections; a failed check, or a page not ready within two
minutes, exits non-zero.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import functools
import http.server
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (file name, path under the site, width, height, a JavaScript condition to wait for)
PAGES = (
    ("home.png", "", 1280, 900, "document.querySelector('.md-nav__link') !== null"),
    ("api_jaxnav.png", "reference/jaxnav/", 1280, 1000, "document.querySelector('.doc-heading') !== null"),
    # a notebook rendered with its committed outputs (mkdocs-jupyter, not executed)
    (
        "notebook_03.png",
        "notebooks/03_monte_carlo/",
        1280,
        1000,
        "document.querySelectorAll('.jp-OutputArea img, .jp-RenderedImage img').length > 0",
    ),
    # material's search runs in a web worker that first builds its index from search_index.json
    (
        "search_run_mc.png",
        "?q=run_mc",
        1280,
        800,
        "document.querySelectorAll('.md-search-result__item').length > 0",
    ),
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _chromium() -> str:
    for name in (os.environ.get("CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    sys.exit("screenshots: no Chromium found (apt-get install chromium, or set CHROMIUM)")


def check_site(site: Path) -> None:
    index = json.loads((site / "search" / "search_index.json").read_text())
    docs = index.get("docs", [])
    if not any("run_filter" in d.get("location", "") for d in docs):
        sys.exit("screenshots: the search index has no entry for run_filter")
    home = (site / "index.html").read_text()
    sections = ("getting-started/", "guide/generic/", "reference/", "design/", "benchmarks/", "changelog/")
    for section in sections:
        if f'href="{section}' not in home:
            sys.exit(f"screenshots: the home page's navigation has no link to {section}")
    print(f"site: {len(docs)} search entries; navigation links present", flush=True)


async def _cdp_page(chromium: str, profile: str):
    """Start headless Chromium with the DevTools protocol; return (process, page websocket URL)."""
    proc = subprocess.Popen(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--remote-debugging-port=0",
            f"--user-data-dir={profile}",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    port_file = Path(profile) / "DevToolsActivePort"
    for _ in range(600):
        if port_file.exists() and port_file.read_text().strip():
            break
        time.sleep(0.1)
    port = port_file.read_text().split()[0]
    for _ in range(100):
        pages = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json").read())
        pages = [p for p in pages if p.get("type") == "page"]
        if pages:
            return proc, pages[0]["webSocketDebuggerUrl"]
        time.sleep(0.1)
    raise RuntimeError("Chromium opened no page")


async def _render_all(chromium: str, port: int, out: Path, timeout: float = 120.0) -> None:
    import websockets  # the DevTools protocol's transport (docs extra)

    with tempfile.TemporaryDirectory() as profile:
        proc, ws_url = await _cdp_page(chromium, profile)
        try:
            async with websockets.connect(ws_url, max_size=None) as ws:
                ids = iter(range(1, 1_000_000))

                async def call(method, **params):
                    i = next(ids)
                    await ws.send(json.dumps({"id": i, "method": method, "params": params}))
                    while True:
                        msg = json.loads(await ws.recv())
                        if msg.get("id") == i:
                            if "error" in msg:
                                raise RuntimeError(f"{method}: {msg['error']}")
                            return msg.get("result", {})

                for name, path, width, height, ready in PAGES:
                    await call(
                        "Emulation.setDeviceMetricsOverride",
                        width=width,
                        height=height,
                        deviceScaleFactor=1,
                        mobile=False,
                    )
                    await call("Page.navigate", url=f"http://127.0.0.1:{port}/{path}")
                    t0 = time.monotonic()
                    while True:
                        check = f"document.readyState === 'complete' && ({ready})"
                        r = await call("Runtime.evaluate", expression=check, returnByValue=True)
                        if r.get("result", {}).get("value") is True:
                            break
                        if time.monotonic() - t0 > timeout:
                            sys.exit(
                                f"screenshots: {path or 'home'}: {ready!r} not true after {timeout:.0f} s"
                            )
                        await asyncio.sleep(0.5)
                    await asyncio.sleep(0.5)  # fonts and the last layout
                    shot = await call("Page.captureScreenshot", format="png")
                    png = out / name
                    png.write_bytes(base64.b64decode(shot["data"]))
                    print(
                        f"{png} ({png.stat().st_size // 1024} kB; ready after {time.monotonic() - t0:.1f} s)",
                        flush=True,
                    )
        finally:
            proc.terminate()
            proc.wait(timeout=30)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshots")
    ap.add_argument("--site", type=Path, default=ROOT / "site")
    ap.add_argument("--no-build", action="store_true", help="use the site already built in --site")
    args = ap.parse_args()
    if not args.no_build:
        subprocess.run(
            [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(args.site)],
            cwd=ROOT,
            check=True,
        )
    check_site(args.site)

    port = _free_port()
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(args.site))
    http.server.SimpleHTTPRequestHandler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        asyncio.run(_render_all(_chromium(), port, args.out))
    finally:
        server.shutdown()


if __name__ == "__main__":
    main()
