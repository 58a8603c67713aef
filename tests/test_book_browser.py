"""The built book in headless Chromium: every page loads without console errors or failed
requests, no image is broken, every video has a duration, and no request leaves localhost.

Needs the built book (``make book``; CI builds it before the tests) and Chromium (Debian's
``chromium``); without either the test is skipped and says why. The browser is driven over the
DevTools protocol with tornado's websocket client (already a dependency of the book tools).
"""
import asyncio
import functools
import http.server
import json
import re
import shutil
import socket
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import pytest

HTML = Path(__file__).resolve().parent.parent / "book" / "_build" / "html"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *a):
        pass


@pytest.fixture(scope="module")
def served_book():
    if not (HTML / "index.html").exists():
        pytest.skip(f"the book is not built ({HTML}); run `make book` first")
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium)")
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(HTML)))
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    port = free_port()
    prof = tmp_path_factory.mktemp("chromium-profile")
    p = subprocess.Popen([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                          "--disable-background-networking", "--disable-component-update",
                          "--disable-default-apps", "--disable-sync", "--metrics-recording-only",
                          f"--remote-debugging-port={port}", f"--user-data-dir={prof}", "about:blank"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ws = None
    for _ in range(200):
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=1) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            if pages:
                ws = pages[0]["webSocketDebuggerUrl"]
                break
        except OSError:
            pass
        time.sleep(0.05)
    if ws is None:
        p.kill()
        pytest.fail("Chromium did not start its DevTools endpoint")
    yield ws
    p.kill()
    p.wait()


class CDP:
    """A minimal DevTools-protocol session over one page target."""

    def __init__(self, conn):
        self.conn, self.n, self.events = conn, 0, []

    async def call(self, method, **params):
        self.n += 1
        my = self.n
        await self.conn.write_message(json.dumps({"id": my, "method": method, "params": params}))
        while True:
            msg = json.loads(await self.conn.read_message())
            if msg.get("id") == my:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    async def wait_for(self, method, timeout=30):
        t0 = time.time()
        while time.time() - t0 < timeout:
            for i, e in enumerate(self.events):
                if e.get("method") == method:
                    return self.events.pop(i)
            msg = await asyncio.wait_for(self.conn.read_message(), timeout)
            self.events.append(json.loads(msg))
        raise TimeoutError(method)


CHECK_JS = """(async () => {
  const imgs = Array.from(document.images);
  await Promise.all(imgs.map(i => i.complete ? null : new Promise(r => { i.onload = i.onerror = r; })));
  const vids = Array.from(document.querySelectorAll('video'));
  await Promise.all(vids.map(v => v.readyState >= 1 ? null :
      new Promise(r => { v.onloadedmetadata = v.onerror = r; setTimeout(r, 10000); })));
  return JSON.stringify({
    broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src),
    images: imgs.length,
    videos: vids.map(v => v.duration),
    mathjax_errors: document.querySelectorAll('mjx-merror').length,
    title: document.title,
    location: location.href});
})()"""


def redirect_target(page):
    """The page a ``<meta http-equiv="Refresh">`` page sends the browser to (Jupyter Book's
    ``index.html`` is one), or None."""
    m = re.search(r'http-equiv="Refresh"\s+content="\d+;\s*url=([^"]+)"', (HTML / page).read_text(), re.I)
    return m.group(1) if m else None


async def inspect(ws_url, url, settle_on=None):
    """Load ``url`` and return what CHECK_JS finds there. For a page that redirects,
    ``settle_on`` is the address it sends the browser to: the check then waits until that page
    has loaded, so that it runs on the page the browser settles on and not on one it is leaving."""
    from tornado.websocket import websocket_connect

    conn = await websocket_connect(ws_url, max_message_size=64 * 2 ** 20)
    cdp = CDP(conn)
    for dom in ("Page", "Network", "Runtime", "Log"):
        await cdp.call(dom + ".enable")
    await cdp.call("Page.navigate", url=url)
    await cdp.wait_for("Page.loadEventFired")
    t0 = time.time()
    while settle_on is not None:
        try:
            here = (await cdp.call("Runtime.evaluate", returnByValue=True,
                                   expression="[location.href, document.readyState]"))["result"]["value"]
        except RuntimeError:  # the page navigated away while being asked
            here = None
        if here == [settle_on, "complete"]:
            break
        if time.time() - t0 > 30:
            raise TimeoutError(f"{url} did not settle on {settle_on} (at {here})")
        await asyncio.sleep(0.1)
    res = json.loads((await cdp.call("Runtime.evaluate", expression=CHECK_JS, awaitPromise=True,
                                     returnByValue=True))["result"]["value"])
    await asyncio.sleep(0.3)  # let late console messages and requests arrive
    try:
        while True:
            cdp.events.append(json.loads(await asyncio.wait_for(conn.read_message(), 0.2)))
    except asyncio.TimeoutError:
        pass
    conn.close()
    ev = cdp.events
    res["requests"] = [e["params"]["request"]["url"] for e in ev if e.get("method") == "Network.requestWillBeSent"]
    res["failed"] = [e["params"].get("errorText") for e in ev if e.get("method") == "Network.loadingFailed"]
    res["http_errors"] = [(e["params"]["response"]["url"], e["params"]["response"]["status"]) for e in ev
                          if e.get("method") == "Network.responseReceived" and e["params"]["response"]["status"] >= 400]
    res["console_errors"] = (
        [e["params"]["args"][0].get("value") for e in ev
         if e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] in ("error", "assert")]
        + [(e["params"]["exceptionDetails"].get("exception", {}).get("description") or e["params"]["exceptionDetails"].get("text"))[:300] for e in ev if e.get("method") == "Runtime.exceptionThrown"]
        + [e["params"]["entry"].get("text") for e in ev
           if e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error"])
    return res


def pages():
    if not HTML.exists():
        return ["index.html"]
    return sorted(p.name for p in HTML.glob("*.html"))


@pytest.mark.parametrize("page", pages())
def test_page_in_browser(served_book, browser, page):
    target = redirect_target(page)
    settle_on = f"{served_book}/{target}" if target else None
    res = asyncio.run(inspect(browser, f"{served_book}/{page}", settle_on=settle_on))
    assert res["location"] == (settle_on or f"{served_book}/{page}"), (page, res["location"])
    assert res["console_errors"] == [], (res["console_errors"], res["http_errors"])
    assert res["failed"] == [] and res["http_errors"] == [], (res["failed"], res["http_errors"])
    assert res["broken"] == [], res["broken"]
    outside = [u for u in res["requests"] if not u.startswith(served_book) and not u.startswith("data:")]
    assert outside == [], f"requests leaving localhost: {outside}"
    assert res["mathjax_errors"] == 0
    for d in res["videos"]:
        assert 9.0 <= d <= 11.0, f"video of {d} s"
