"""The Rerun web viewer in a real browser: a short ``yoyo run`` recording served with
``rerun --serve-web`` and opened in headless Chromium (Debian's ``chromium``, which ``.ci/run``
installs), driven through the DevTools protocol as ``docs/screenshot_viewer.py`` does.

Checks, from inside the page:

- the recording loads: the viewer's own copy of it (``WebHandle.save_recording()``) holds every
  entity of the ``.rrd`` file;
- with the blueprint's views: the viewer's active blueprint (``WebHandle.save_blueprint()``)
  has exactly the views, by class and name, of :func:`yoyo.tools.viewer.rerun_logger.blueprint` saved
  with the SDK;
- no error in the page: no uncaught exception, no panic, no console error, no failed request
  to the local servers. The only errors allowed are failed fetches of the viewer's internet
  extras (fonts, example list, update check, analytics): this machine has no network and the
  browser resolves no name but 127.0.0.1, so each such request fails at once.

Every process it starts (the Rerun server, Chromium and their children, in their own process
groups) is ended in a ``finally``; the whole browser session is bounded by ``SESSION_TIMEOUT``.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

rr = pytest.importorskip("rerun")
websockets = pytest.importorskip("websockets")

CHROMIUM = shutil.which("chromium")
SESSION_TIMEOUT = 150.0        # s: load of the ~30 MB viewer in software WebGL on 2 busy cores

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")

#: injected before the page's scripts: keep the viewer's WebHandle where the test can reach it
HOOK = """
document.addEventListener('DOMContentLoaded', () => {
  const C = wasm_bindgen.WebHandle;
  wasm_bindgen.WebHandle = class extends C {
    constructor(o) { super(o); window.__yoyo_handle = this; }
  };
});
"""

#: evaluated in the page: the size of the viewer's copy of the recording [bytes] (-1: none yet)
SIZE = """(() => {
  const h = window.__yoyo_handle;
  if (!h) return -1;
  if (h.has_panicked()) return -2;
  try { return h.save_recording().length; } catch (e) { return -1; }   // "No active recording"
})()"""

#: evaluated in the page: the viewer's recording and active blueprint, base64
PROBE = """(() => {
  const h = window.__yoyo_handle;
  if (h.has_panicked()) return JSON.stringify({panic: h.panic_message() || "panic"});
  const rec = h.save_recording();
  const b64 = (a) => { let s = ''; for (let i = 0; i < a.length; i += 0x8000)
                         s += String.fromCharCode.apply(null, a.subarray(i, i + 0x8000));
                       return btoa(s); };
  return JSON.stringify({recording: b64(rec), blueprint: b64(h.save_blueprint())});
})()"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, seconds: float):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            return urllib.request.urlopen(url, timeout=1)
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"{url} did not answer within {seconds:g} s")


def _stop(proc: subprocess.Popen) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=10)
            return
        except subprocess.TimeoutExpired:
            continue


def _entities(path: Path, blueprint: bool = False) -> dict[str, dict]:
    """{entity path: {ViewBlueprint component: last value}} of the first recording (or
    blueprint) store."""
    reader = rr.chunk.RrdReader(str(path))
    store = reader.blueprints()[0] if blueprint else reader.recordings()[0]
    out: dict[str, dict] = {}
    for chunk in reader.stream(store=store):
        rb = chunk.to_record_batch()
        ent = out.setdefault(chunk.entity_path, {})
        for n in rb.schema.names:
            if n.startswith("ViewBlueprint:"):         # (time columns need pandas to read)
                ent[n] = rb.column(n).to_pylist()[-1]
    return out


def _first(v):
    return v[0] if isinstance(v, list) else v


def _views(entities: dict[str, dict]) -> list[tuple[str, str]]:
    """Sorted (view class, display name) of a blueprint's views."""
    out = []
    for path, comps in entities.items():
        cls = comps.get("ViewBlueprint:class_identifier")
        if path.startswith("/view/") and cls is not None:
            name = comps.get("ViewBlueprint:display_name")
            out.append((_first(cls), _first(name)))
    return sorted(out)


async def _session(cdp_port: int, url: str) -> dict:
    end = time.monotonic() + 30
    while True:                          # the DevTools endpoint answers before it lists the page
        try:
            tabs = json.load(_wait_http(f"http://127.0.0.1:{cdp_port}/json", 30))
            ws_url = next(t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page")
            break
        except (ValueError, StopIteration):
            assert time.monotonic() < end, "Chromium listed no page"
            await asyncio.sleep(0.3)
    events: list[dict] = []
    async with websockets.connect(ws_url, max_size=500_000_000) as ws:
        n = 0

        async def call(method, **params):
            nonlocal n
            n += 1
            await ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:
                msg = json.loads(await ws.recv())
                if msg.get("id") == n:
                    return msg
                events.append(msg)

        for domain in ("Runtime", "Log", "Page", "Network"):
            await call(f"{domain}.enable")
        await call("Page.addScriptToEvaluateOnNewDocument", source=HOOK)
        await call("Emulation.setDeviceMetricsOverride", width=1600, height=1000,
                   deviceScaleFactor=1, mobile=False)
        await call("Page.navigate", url=url)
        sizes = []
        while len(sizes) < 3 or sizes[-1] <= 0 or len(set(sizes[-3:])) > 1:   # loaded, and stable
            await asyncio.sleep(1.0)
            r = await call("Runtime.evaluate", expression=SIZE, returnByValue=True)
            sizes.append(r["result"]["result"]["value"])
            if sizes[-1] == -2:
                break                          # panicked: PROBE reports it
        r = await call("Runtime.evaluate", expression=PROBE, returnByValue=True)
        state = json.loads(r["result"]["result"]["value"])
    state["events"] = events
    return state


def _page_errors(events: list[dict]) -> tuple[list[str], list[str]]:
    """(errors, failed requests to other hosts) of the page's DevTools events."""
    urls = {}
    errors, external = [], []
    for e in events:
        m, p = e.get("method"), e.get("params", {})
        if m == "Network.requestWillBeSent":
            urls[p["requestId"]] = p["request"]["url"]
        elif m == "Network.loadingFailed":
            u = urls.get(p["requestId"], "?")
            host = urllib.parse.urlsplit(u).hostname
            (external if host not in ("127.0.0.1", "localhost", None) else errors).append(
                f"request failed: {u} ({p.get('errorText')})")
        elif m == "Runtime.exceptionThrown":
            errors.append(f"exception: {json.dumps(p.get('exceptionDetails'))[:300]}")
        elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
            errors.append(f"console: {text[:300]}")
        elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
            entry = p["entry"]
            host = urllib.parse.urlsplit(entry.get("url", "")).hostname
            if entry.get("source") == "network" and host not in ("127.0.0.1", "localhost"):
                continue                           # the same failed external request
            errors.append(f"log: {entry.get('text')} {entry.get('url', '')}")
    # a failed external fetch also shows as "TypeError: Failed to fetch" in the console:
    # one per failed external request at most
    is_fetch = [x.startswith("console: TypeError: Failed to fetch") for x in errors]
    fetch = [x for x, f in zip(errors, is_fetch) if f]
    others = [x for x, f in zip(errors, is_fetch) if not f]
    if len(fetch) > len(external):
        others += fetch[len(external):]
    return others, external


def test_recording_loads_in_the_web_viewer(tmp_path):
    from yoyo.tools.cli.main import main
    from yoyo.tools.viewer.rerun_logger import APP_ID, blueprint

    rrd = tmp_path / "run.rrd"
    assert main(["run", "--duration", "1.5", "--no-progress", "--rrd", str(rrd)]) == 0
    expected_bp = tmp_path / "expected.rbl"
    blueprint().save(APP_ID, str(expected_bp))

    rerun_exe = Path(sys.executable).with_name("rerun")
    web, grpc, cdp = _free_port(), _free_port(), _free_port()
    profile = tempfile.mkdtemp(prefix="yoyo-chromium-")
    procs = []
    try:
        procs.append(subprocess.Popen(
            [str(rerun_exe) if rerun_exe.exists() else "rerun", "--serve-web", "--web-viewer-port",
             str(web), "--port", str(grpc), str(rrd)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        procs.append(subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
             f"--user-data-dir={profile}", f"--remote-debugging-port={cdp}",
             "--remote-allow-origins=*", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        _wait_http(f"http://127.0.0.1:{web}/", 30)
        proxy = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
        state = asyncio.run(asyncio.wait_for(
            _session(cdp, f"http://127.0.0.1:{web}/?url={proxy}"), SESSION_TIMEOUT))
    finally:
        for proc in reversed(procs):
            _stop(proc)
        shutil.rmtree(profile, ignore_errors=True)

    assert "panic" not in state, state.get("panic")
    errors, external = _page_errors(state.pop("events"))
    assert not errors, errors
    print(f"page: no errors; {len(external)} failed requests to internet hosts (no network here)")

    seen_rec = tmp_path / "seen.rrd"
    seen_rec.write_bytes(base64.b64decode(state["recording"]))
    seen_bp = tmp_path / "seen.rbl"
    seen_bp.write_bytes(base64.b64decode(state["blueprint"]))
    file_entities = set(_entities(rrd))
    assert {e.split("/")[1] for e in file_entities} >= {"real", "virtual", "plots", "events"}
    missing = file_entities - set(_entities(seen_rec))
    assert not missing, sorted(missing)
    want = _views(_entities(expected_bp, blueprint=True))
    assert len(want) == 2 + 10 + 1     # two 3D views, nine plots and the parameters, the event log
    assert _views(_entities(seen_bp, blueprint=True)) == want
