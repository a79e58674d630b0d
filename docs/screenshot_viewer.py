"""Screenshot of the Rerun web viewer showing a recording (how docs/rerun_viewer.png is made).

Needs Debian's chromium (``apt-get install chromium``; not a Python dependency of the project).
It serves the recording with ``rerun --serve-web``, opens the web viewer in headless Chromium
(software WebGL), waits for it to load, and saves a PNG through the DevTools protocol::

    yoyo run --duration 10 --rrd /tmp/run.rrd
    python docs/screenshot_viewer.py /tmp/run.rrd docs/rerun_viewer.png --wait 40
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

import websockets

WEB_PORT, GRPC_PORT, CDP_PORT = 9090, 9877, 9333


def _wait_http(url: str, seconds: float = 20.0):
    end = time.time() + seconds
    while time.time() < end:
        try:
            return urllib.request.urlopen(url, timeout=1)
        except OSError:
            time.sleep(0.2)
    raise SystemExit(f"screenshot_viewer: {url} did not answer within {seconds:g} s")


async def _capture(ws_url: str, url: str, out: str, wait: float, size: tuple[int, int]) -> None:
    async with websockets.connect(ws_url, max_size=100_000_000) as ws:
        n = 0

        async def call(method, **params):
            nonlocal n
            n += 1
            await ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:
                msg = json.loads(await ws.recv())
                if msg.get("id") == n:
                    return msg

        await call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1],
                   deviceScaleFactor=1, mobile=False)
        await call("Page.navigate", url=url)
        await asyncio.sleep(wait)
        shot = await call("Page.captureScreenshot", format="png")
        with open(out, "wb") as fh:
            fh.write(base64.b64decode(shot["result"]["data"]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rrd")
    p.add_argument("png")
    p.add_argument("--wait", type=float, default=40.0, help="seconds to let the viewer load")
    args = p.parse_args(argv)
    chromium = shutil.which("chromium")
    rerun = shutil.which("rerun", path=str(__import__("pathlib").Path(sys.executable).parent))
    if not chromium or not rerun:
        print("screenshot_viewer: needs `chromium` on PATH and the rerun-sdk's `rerun`", file=sys.stderr)
        return 2
    # own process groups: the `rerun` entry point runs the viewer binary as a child, and a
    # server left behind keeps a core busy
    server = subprocess.Popen([rerun, "--serve-web", "--web-viewer-port", str(WEB_PORT),
                               "--port", str(GRPC_PORT), args.rrd],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    profile = tempfile.mkdtemp(prefix="chromium-")
    browser = subprocess.Popen(
        [chromium, "--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", f"--remote-debugging-port={CDP_PORT}", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        _wait_http(f"http://127.0.0.1:{WEB_PORT}/")
        tabs = json.load(_wait_http(f"http://127.0.0.1:{CDP_PORT}/json"))
        ws_url = next(t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page")
        viewer = (f"http://127.0.0.1:{WEB_PORT}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"
                  f"{GRPC_PORT}%2Fproxy")
        asyncio.run(_capture(ws_url, viewer, args.png, args.wait, (1600, 1000)))
    finally:
        for proc in (browser, server):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)
        shutil.rmtree(profile, ignore_errors=True)
    print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
