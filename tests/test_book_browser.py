"""The built book in headless Chromium: every page loads without console errors or failed
requests, no image is broken, every video has a duration, no request leaves localhost, and no
table is left as text (a markdown table that did not parse shows as lines of ``| … |`` in a
paragraph; :data:`TEXT_TABLES_JS` finds them, and a test on small pages shows that it does).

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
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium)")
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


#: A function of the page: the text blocks outside <table>, <pre> and <code> (and scripts,
#: styles and typeset math) that hold a markdown table left as text, a line that starts and ends
#: with "|" and has another "|" between them, or a separator line ("|---|---|", ":--:" and all):
#: [{tag, text}] with the block's text cut to 200 characters. The text nodes of one block (its
#: inline elements' included) are joined in order, so that a row split by emphasis or a link
#: still reads as one line.
TEXT_TABLES_JS = r"""(() => {
  const SKIP = new Set(['TABLE', 'PRE', 'CODE', 'KBD', 'SAMP', 'SCRIPT', 'STYLE', 'TEXTAREA', 'TEMPLATE',
                        'NOSCRIPT', 'SVG', 'MATH', 'MJX-CONTAINER']);
  const BLOCK = 'p, li, dd, dt, blockquote, h1, h2, h3, h4, h5, h6, figcaption, caption, div, section, ' +
                'article, main, aside, header, footer, nav, body';
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_ELEMENT | NodeFilter.SHOW_TEXT, {
    acceptNode: n => n.nodeType === Node.ELEMENT_NODE
      ? (SKIP.has(n.tagName.toUpperCase()) ? NodeFilter.FILTER_REJECT : NodeFilter.FILTER_SKIP)
      : NodeFilter.FILTER_ACCEPT});
  const text = new Map();
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const b = n.parentElement.closest(BLOCK) || document.body;
    text.set(b, (text.get(b) || '') + n.nodeValue);
  }
  const row = /^\|(?:[^|]*\|){2,}$/;
  const sep = /^\|?\s*:?-{3,}:?\s*(?:\|\s*:?-{3,}:?\s*)+\|?$/;
  const found = [];
  for (const [b, t] of text) {
    const lines = t.split(/\r?\n/).map(l => l.trim());
    if (lines.some(l => row.test(l) || sep.test(l)))
      found.push({tag: b.tagName.toLowerCase(), text: t.trim().slice(0, 200)});
  }
  return found;
})()"""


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
    text_tables: TEXT_TABLES,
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
    res = json.loads((await cdp.call("Runtime.evaluate", expression=CHECK_JS.replace("TEXT_TABLES", TEXT_TABLES_JS),
                                     awaitPromise=True,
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
    assert res["text_tables"] == [], f"tables left as text: {res['text_tables']}"
    for d in res["videos"]:
        assert 9.0 <= d <= 11.0, f"video of {d} s"


async def text_tables_of(ws_url, html):
    """What :data:`TEXT_TABLES_JS` finds on a page of the given HTML (loaded as a data: URL)."""
    import base64

    from tornado.websocket import websocket_connect

    conn = await websocket_connect(ws_url, max_message_size=64 * 2 ** 20)
    cdp = CDP(conn)
    await cdp.call("Page.enable")
    await cdp.call("Page.navigate", url="data:text/html;charset=utf-8;base64,"
                   + base64.b64encode(html.encode()).decode())
    await cdp.wait_for("Page.loadEventFired")
    res = (await cdp.call("Runtime.evaluate", expression=TEXT_TABLES_JS, returnByValue=True))["result"]["value"]
    conn.close()
    return res


#: pages with a table left as text, as a broken table comes out of the book's markdown
BROKEN = {
    "separator one column short": "<p>| quantity | paper | ours | note |\n|---|---|---|\n| U | 0.5 | 0.12 | n |</p>",
    "a row split by emphasis": "<div><p>text</p><p>| <em>U</em> (L/s) | 0.5 | <a href='#'>0.12</a> |</p></div>",
    "separator only, aligned": "<li>|:---|---:|:--:|</li>",
    "rows in a cell's output": "<div class='cell_output'><div class='output text_html'>| a | b |<br>\n| 1 | 2 |"
                               "</div></div>",
}
#: pages with "|" where it belongs: tables, code, preformatted text, prose and math
FINE = ("<table><tr><th>a</th><th>b</th></tr><tr><td>| 1 |</td><td>2</td></tr></table>"
        "<pre>| a | b |\n|---|---|\n| 1 | 2 |</pre><p>code: <code>| a | b |</code></p>"
        "<p>the norm |u| of u, and a | b, and ---</p><p>\\(|x| + |y|\\)</p><p>|x|</p>")


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_text_table_detector_finds_a_table_left_as_text(browser, case):
    found = asyncio.run(text_tables_of(browser, f"<html><body><h1>t</h1>{BROKEN[case]}</body></html>"))
    assert len(found) == 1, found
    assert found[0]["text"].lstrip().startswith(("|", "text")), found


def test_text_table_detector_passes_tables_code_and_prose(browser):
    assert asyncio.run(text_tables_of(browser, f"<html><body>{FINE}</body></html>")) == []
