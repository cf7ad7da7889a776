"""report.html: the Markdown report as one self-contained page, checked with the standard library's HTML
parser (structure, embedded figures byte for byte, anchors) and opened in a real headless Chromium (every
figure decoded, no console error, no failed resource)."""
from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from analysis.html import markdown_to_html
from analysis.report import build_report
from testkit import _run

CHROMIUM = "chromium"


def need_program(name: str) -> str:
    """The program's path; skip without it — or FAIL when CI=true (.ci/run installs it), like need_package."""
    path = shutil.which(name)
    if path is None:
        why = f"{name} is not on PATH (Debian: apt-get install -y {name})"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{why} (CI=true: this test must not be skipped)")
        pytest.skip(why)
    return path


class _Page(HTMLParser):
    """What the page holds: tags in order, ids, links, images' src, tables as lists of rows of cell texts."""

    def __init__(self):
        super().__init__()
        self.tags, self.ids, self.hrefs, self.imgs, self.tables, self.captions = [], set(), [], [], [], []
        self._cell = None
        self._cap = None
        self.external = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and "href" in a:
            self.hrefs.append(a["href"])
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag in ("script", "link", "iframe") or (tag == "img" and not a.get("src", "").startswith("data:")):
            self.external.append(tag)
        if tag == "table":
            self.tables.append([])
        if tag == "tr":
            self.tables[-1].append([])
        if tag in ("td", "th"):
            self._cell = []
        if tag == "figcaption":
            self._cap = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None
        if tag == "figcaption":
            self.captions.append("".join(self._cap))
            self._cap = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._cap is not None:
            self._cap.append(data)


def _sweep(root: Path):
    """A two-level ablation (no episode run: summaries with known values), enough for tables and figures."""
    for av in ("plain", "emotional"):
        for s in range(3):
            m = {"time_to_goal_s": 5.0 + s + (av == "plain"), "min_clearance_m": 0.02 * (s + 1), "collisions": 0}
            _run(root / f"avoider={av},seed={s}", s, [f"avoider={av}"], m, config={"avoider.name": av})


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("html")
    _sweep(root / "sweep")
    md = build_report([root / "sweep"], root / "rep", progress=False, draw_logs=False)
    return md


def test_html_holds_the_markdown_tables_figures_and_a_table_of_contents(report):
    md = report.read_text()
    html_path = report.with_suffix(".html")
    assert html_path.exists()
    page = _Page()
    page.feed(html_path.read_text())
    # every figure embedded, byte for byte, each with its caption; nothing fetched from outside
    pngs = re.findall(r"^!\[[^\]]*\]\(([^)]+\.png)\)$", md, flags=re.M)
    assert pngs and len(page.imgs) == len(pngs)
    for src, name in zip(page.imgs, pngs):
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]) == (report.parent / name).read_bytes()
    assert len(page.captions) == len(pngs) and all(c.startswith("Figure ") for c in page.captions)
    assert page.external == []
    # every Markdown table, with as many rows and cells (an escaped | stays inside its cell)
    md_tables = re.findall(r"((?:^\|.*\|$\n?)+)", md, flags=re.M)
    assert len(page.tables) == len(md_tables)
    for t, mt in zip(page.tables, md_tables):
        rows = [r for r in mt.strip().split("\n") if not re.match(r"^\|(---\|)+$", r)]
        assert len(t) == len(rows)
        assert all(len(r) == len(re.split(r"(?<!\\)\|", rows[0].strip()[1:-1])) for r in t)
    # a table of contents: one link per ## and ### heading, each to an existing anchor
    heads = re.findall(r"^#{2,3} ", md, flags=re.M)
    toc = [h for h in page.hrefs if h.startswith("#")]
    assert len(toc) == len(heads) and all(h[1:] in page.ids for h in toc)


def test_converter_subset():
    out = markdown_to_html("# T\n\n## A `x|y` <b>\n\n- one *em* **b**\n- two\n\n| a | b |\n|---|---|\n| 1 \\| 2 | `c` |\n"
                           "\n![f](missing.png)\n\n*Figure 1.* cap\n\n```\n<raw>\n```\n", Path("/nonexistent"))
    p = _Page()
    p.feed(out)
    assert p.tables == [[["a", "b"], ["1 | 2", "c"]]]
    assert "&lt;b&gt;" in out and "&lt;raw&gt;" in out and "<b>" not in out  # text is escaped
    assert "<em>em</em>" in out and "<strong>b</strong>" in out and out.count("<li>") == 2
    assert p.imgs == [] and "figure not found: missing.png" in out  # a note, never a broken image
    assert p.captions == ["Figure 1. cap"]


_HOOK = ("<script>window.__errs=[];addEventListener('error',e=>__errs.push(String(e.message||"
         "(e.target&&e.target.tagName)+' failed to load')),true);"
         "addEventListener('unhandledrejection',e=>__errs.push(String(e.reason)));"
         "for(const k of ['error','warn']){const o=console[k];console[k]=function(){"
         "__errs.push(k+': '+[...arguments].join(' '));o.apply(console,arguments)}}</script>")
_CHECK = ("<script>addEventListener('load',()=>{const r={imgs:[...document.images].map(i=>[i.complete,"
          "i.naturalWidth,i.naturalHeight]),errs:__errs,toc:document.querySelectorAll('nav a').length,"
          "tables:document.querySelectorAll('table').length};const p=document.createElement('pre');"
          "p.id='__result';p.textContent=JSON.stringify(r);document.body.appendChild(p)})</script>")


@pytest.mark.slow
def test_report_html_renders_every_figure_in_headless_chromium(report, tmp_path):
    exe = need_program(CHROMIUM)
    html_text = report.with_suffix(".html").read_text()
    n_figs = len(re.findall(r"^!\[", report.read_text(), flags=re.M))
    # the page as written, with a probe: error hooks first in <head>, a check after the load event
    probe = tmp_path / "probe.html"
    probe.write_text(html_text.replace("<head>", "<head>" + _HOOK, 1).replace("</body>", _CHECK + "</body>", 1))
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
           f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
           "--virtual-time-budget=5000", "--dump-dom", probe.as_uri()]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    m = re.search(r'<pre id="__result">(.*?)</pre>', r.stdout, flags=re.S)
    assert m, f"no result from chromium (exit {r.returncode}): {r.stderr[-2000:]}"
    res = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))
    assert len(res["imgs"]) == n_figs >= 1
    assert all(done and w > 100 and h > 100 for done, w, h in res["imgs"]), res["imgs"]  # every figure decoded
    assert res["errs"] == []
    # the browser's own log of the page's console (the hooks above catch what the page says; this what it
    # says before them or outside them)
    assert [ln for ln in r.stderr.splitlines() if ":CONSOLE" in ln] == []
    assert res["toc"] >= 3 and res["tables"] >= 2
