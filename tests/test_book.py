"""The rendered book (``make book``), opened in headless Chromium with the network off.

Every page of ``docs/_build/html`` is loaded from a local HTTP server on 127.0.0.1 and checked:
no console error, no failed request, every equation typeset by MathJax (no raw ``$``, ``$$``,
``\\(`` or ``\\[`` left in the text, no MathJax error), every image loaded, every internal link
pointing to an existing page and anchor; the search page finds "Riccati" and "erratum". A last
test checks, on the built files alone, that the API reference documents every public name of
the package.

The browser is driven by Selenium through ChromeDriver (Debian: ``apt-get install chromium
chromium-driver``). Where either is missing, or the book is not built, the tests skip and say
why (they fail instead where ``R50LIB_BOOK_REQUIRED=1``, as ``.ci/run`` sets).
``R50LIB_BOOK_SCREENSHOTS=DIR`` saves screenshots of the landing page, chapter 02 and an API
page into DIR.
"""

from __future__ import annotations

import functools
import html.parser
import http.server
import importlib
import json
import os
import pkgutil
import re
import shutil
import tempfile
import threading
import urllib.parse
from pathlib import Path

import pytest

import r50lib

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
BOOK = ROOT / "docs" / "_build" / "html"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1280,900",
         # the network off: every host but the local server resolves to nothing
         "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1")
SEARCH_TERMS = ("Riccati", "erratum")
SCREENSHOTS = {"landing": "index.html", "chapter02": "chapters/02_derivation_hjb_riccati.html",
               "api": "api/r50lib.tracking.html", "notation": "notation.html"}

# Text that MathJax leaves alone when it fails to typeset: TeX delimiters. Code (pre, code, the
# signatures of the API reference) and MathJax's own output are removed before looking.
RAW_MATH = re.compile(r"\$|\\\(|\\\)|\\\[|\\\]")
PAGE_REPORT_JS = r"""
const done = arguments[arguments.length - 1];
const ready = (window.MathJax && MathJax.startup && MathJax.startup.promise)
    ? MathJax.startup.promise : Promise.resolve();
ready.then(async () => {
  const imgs = Array.from(document.images);
  for (const img of imgs) { img.loading = "eager"; }
  await Promise.all(imgs.map(img => img.complete ? null : new Promise(r => {
      img.addEventListener("load", r); img.addEventListener("error", r);
      setTimeout(r, 10000); })));
  const main = (document.querySelector("main") || document.body).cloneNode(true);
  main.querySelectorAll("script, style, pre, code, .sig, mjx-container, mjx-assistive-mml, .MathJax")
      .forEach(e => e.remove());
  done({
    text: main.textContent,
    mathErrors: Array.from(document.querySelectorAll("mjx-merror"))
        .map(e => e.getAttribute("data-mjx-error") || e.textContent).slice(0, 5),
    badImages: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src),
    links: Array.from(document.querySelectorAll("a[href]")).map(a => a.href),
    ids: Array.from(document.querySelectorAll("[id], a[name]")).map(e => e.id || e.name),
  });
}).catch(e => done({error: String(e)}));
"""


def _skip(why: str):
    """Skip, or fail where the browser test must run (R50LIB_BOOK_REQUIRED=1, as in CI)."""
    if os.environ.get("R50LIB_BOOK_REQUIRED") == "1":
        pytest.fail(why + "; R50LIB_BOOK_REQUIRED=1 says it must run")
    pytest.skip(why)


def _browser() -> tuple[str, str] | None:
    exe = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                if shutil.which(n)), None)
    driver = shutil.which("chromedriver")
    return (exe, driver) if exe and driver else None


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def server():
    if not (BOOK / "index.html").is_file():
        _skip(f"the book is not built ({BOOK} has no index.html): run `make book` first")
    handler = functools.partial(_Quiet, directory=str(BOOK))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def driver(server):
    found = _browser()
    if found is None:
        _skip("no Chromium and ChromeDriver on this machine, so the book was not opened in "
                    "a browser (Debian: apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    from selenium.webdriver.chrome.service import Service

    os.environ.setdefault("SE_OFFLINE", "true")  # Selenium Manager must not look for a driver
    profile = tempfile.mkdtemp(prefix="r50lib-book-test-")
    options = webdriver.ChromeOptions()
    options.binary_location = found[0]
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    browser = webdriver.Chrome(options=options, service=Service(executable_path=found[1]))
    browser.set_script_timeout(60)
    browser.set_page_load_timeout(60)
    yield browser
    browser.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _pages() -> list[str]:
    return sorted(p.relative_to(BOOK).as_posix() for p in BOOK.rglob("*.html")
                  if not p.relative_to(BOOK).as_posix().startswith("_"))


def _failed_requests(entries, urls: dict, ignored: set) -> list[str]:
    """The requests that failed or answered >= 400; ``urls`` maps request ids to URLs."""
    failed = []
    for entry in entries:
        msg = json.loads(entry["message"])["message"]
        params = msg.get("params", {})
        rid = params.get("requestId")
        if rid in ignored:
            continue
        if msg["method"] == "Network.requestWillBeSent":
            urls[rid] = params["request"]["url"]
        elif msg["method"] == "Network.responseReceived" and params["response"]["status"] >= 400:
            failed.append(f"{params['response']['status']} {params['response']['url']}")
        elif msg["method"] == "Network.loadingFailed":
            failed.append(f"{params.get('errorText')} {urls.get(rid, '(a request of unknown URL)')}")
    return failed


def _request_ids(entries) -> set:
    return {json.loads(e["message"])["message"].get("params", {}).get("requestId") for e in entries}


@pytest.fixture(scope="module")
def visits(driver, server):
    """Load every page once; per page the console errors, failed requests and the DOM report."""
    out, urls = {}, {}
    shots = os.environ.get("R50LIB_BOOK_SCREENSHOTS")
    # Chromium's own start page (its new-tab page, which asks for hosts it cannot resolve)
    # is not the book's: the requests made before the first page are left out.
    driver.get("about:blank")
    ignored = _request_ids(driver.get_log("performance"))
    for page in _pages():
        driver.get(server + page)
        report = driver.execute_async_script(PAGE_REPORT_JS)
        report["console"] = [e["message"] for e in driver.get_log("browser")
                             if e["level"] == "SEVERE"]
        report["failed"] = _failed_requests(driver.get_log("performance"), urls, ignored)
        out[page] = report
        if shots:
            for name, shot in SCREENSHOTS.items():
                if shot == page:
                    Path(shots).mkdir(parents=True, exist_ok=True)
                    driver.save_screenshot(str(Path(shots) / f"{name}.png"))
    return out


def test_every_page_was_visited(visits):
    assert {"index.html", "notation.html", "NOTES.html", "search.html"} <= set(visits)
    assert sum(p.startswith("chapters/") for p in visits) >= 10
    assert [p for p, r in visits.items() if "error" in r] == []


def test_no_console_error(visits):
    assert {p: r["console"] for p, r in visits.items() if r["console"]} == {}


def test_no_failed_request(visits):
    assert {p: r["failed"] for p, r in visits.items() if r["failed"]} == {}


def test_every_equation_typeset(visits):
    raw = {}
    for page, r in visits.items():
        hits = [" ".join(r["text"][max(0, m.start() - 40):m.end() + 40].split())
                for m in RAW_MATH.finditer(r["text"])]
        if hits or r["mathErrors"]:
            raw[page] = {"raw": hits[:5], "mathjax errors": r["mathErrors"]}
    assert raw == {}


def test_every_image_loaded(visits):
    assert {p: r["badImages"] for p, r in visits.items() if r["badImages"]} == {}


def test_every_internal_link_resolves(visits, server):
    ids = {page: set(r["ids"]) for page, r in visits.items()}
    broken = []
    for page, r in visits.items():
        for href in r["links"]:
            if not href.startswith(server):
                continue
            url = urllib.parse.urlsplit(href[len(server) - 1:])
            path = urllib.parse.unquote(url.path).lstrip("/") or "index.html"
            if path.endswith("/"):
                path += "index.html"
            if not (BOOK / path).is_file():
                broken.append(f"{page}: {href} (no such file)")
            elif url.fragment and path in ids and urllib.parse.unquote(url.fragment) not in ids[path]:
                broken.append(f"{page}: {href} (no such anchor)")
    assert broken == []


@pytest.mark.parametrize("term", SEARCH_TERMS)
def test_search_finds(driver, server, term):
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(f"{server}search.html?q={urllib.parse.quote(term)}")
    # Sphinx's search page lists its hits in #search-results and, once done, writes a summary
    WebDriverWait(driver, 30).until(lambda d: d.execute_script(
        "return document.querySelectorAll('#search-results li').length > 0"
        " || !!document.querySelector('#search-results .search-summary, #search-results p');"))
    count = len(driver.find_elements("css selector", "#search-results li"))
    assert count > 0, f"the search page found nothing for {term!r}"


class _Ids(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids = set()

    def handle_starttag(self, tag, attrs):
        self.ids.update(v for k, v in attrs if k == "id" and v)


def _public_names():
    """(page, anchor) for every name of every public module's ``__all__``, and the package's."""
    modules = sorted(m.name for m in pkgutil.iter_modules(r50lib.__path__) if not m.name.startswith("_"))
    for name in modules:
        module = importlib.import_module(f"r50lib.{name}")
        yield f"api/r50lib.{name}.html", f"module-r50lib.{name}"
        for public in getattr(module, "__all__", ()):
            yield f"api/r50lib.{name}.html", f"r50lib.{name}.{public}"
    for public in r50lib.__all__:
        obj = getattr(r50lib, public)
        home = obj.__name__ if isinstance(obj, type(r50lib)) else obj.__module__
        anchor = f"module-{home}" if home == getattr(obj, "__name__", None) else f"{home}.{public}"
        yield ("api/index.html" if home == "r50lib" else f"api/{home}.html"), anchor


def test_api_reference_has_every_public_name():
    if not (BOOK / "api" / "index.html").is_file():
        _skip(f"the book is not built ({BOOK}): run `make book` first")
    parsed, missing = {}, []
    for page, anchor in _public_names():
        if page not in parsed:
            parser = _Ids()
            path = BOOK / page
            parser.feed(path.read_text(encoding="utf-8") if path.is_file() else "")
            parsed[page] = parser.ids
        if anchor not in parsed[page]:
            missing.append(f"{anchor} (in {page})")
    assert missing == []


def test_the_chapters_link_to_the_api_reference():
    # docs/conf.py turns an inline literal naming a documented object into a link to it
    if not (BOOK / "chapters").is_dir():
        _skip(f"the book is not built ({BOOK}): run `make book` first")
    text = (BOOK / "chapters" / "03_riccati_solution.html").read_text(encoding="utf-8")
    assert 'href="../api/r50lib.riccati.html#r50lib.riccati.care"' in text


def test_equation_and_erratum_numbers_link_to_their_pages():
    if not (BOOK / "equations.html").is_file():
        _skip(f"the book is not built ({BOOK}): run `make book` first")
    page = _Ids()
    page.feed((BOOK / "equations.html").read_text(encoding="utf-8"))
    assert {f"eq-{n}" for n in range(1, 59)} <= page.ids
    frames = (BOOK / "api" / "r50lib.frames.html").read_text(encoding="utf-8")
    assert 'href="../equations.html#eq-58"' in frames
    assert 'href="../NOTES.html#erratum-8"' in frames   # "erratum N" links to the errata page


#: Per solution on an exercise page: whether it is open and whether a reader sees its code
#: (``innerText`` is the rendered text: empty for what a closed ``<details>`` hides).
SOLUTIONS_JS = """
return Array.from(document.querySelectorAll('details.hide')).map(
    d => ({open: d.open, shown: Array.from(d.querySelectorAll('pre'))
                               .some(p => p.innerText.trim().length > 0)}));
"""


def test_the_exercise_solutions_are_collapsed(driver, server):
    from r50lib import exercises

    pages = {p.stem[:2]: p for p in (BOOK / "chapters" / "exercises").glob("[0-9][0-9]_*.html")}
    assert sorted(pages) == list(exercises.CHAPTERS)
    for chapter, page in sorted(pages.items()):
        driver.get(server + page.relative_to(BOOK).as_posix())
        solutions = driver.execute_script(SOLUTIONS_JS)
        expected = sum(exercises.chapter(name) == chapter for name in exercises.names())
        assert len(solutions) == expected, f"{page.name}: {len(solutions)} solutions, {expected} exercises"
        assert not any(s["open"] or s["shown"] for s in solutions), f"{page.name}: a solution is open"
