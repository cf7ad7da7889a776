"""The report as one self-contained HTML file: ``report.html`` beside ``report.md``, converted from it.

A small converter of the Markdown subset the report writes (:mod:`analysis.render`, :mod:`analysis.markdown`):
ATX headings, pipe tables (with ``\\|`` escapes), image lines ``![alt](file.png)``, a caption paragraph
``*Figure k.* ...`` right after an image (the two become one ``<figure>`` with its ``<figcaption>``),
bullet lists, fenced code, paragraphs; inline ``code``, ``**bold**``, ``*emphasis*``. Everything else is
text, HTML-escaped. The figures are embedded as base64 PNG (``data:`` URIs: the file opens anywhere, offline,
alone); a figure whose file is missing becomes a visible note, never a broken image. A table of contents
with anchors (the ``##`` and ``###`` headings) opens the page. No script, no external resource.
"""
from __future__ import annotations

import base64
import html
import os
import re
import tempfile
from pathlib import Path
from typing import List, Tuple

__all__ = ["markdown_to_html", "write_html"]

_IMAGE = re.compile(r"^!\[([^\]]*)\]\(([^)\s]+)\)\s*$")
_CAPTION = re.compile(r"^\*Figure \d+\.\*")
_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; max-width: 1180px; margin: 1.5em auto;
       padding: 0 1em; line-height: 1.45; color: #1a1a1a; }
h1, h2, h3 { line-height: 1.2; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
nav.toc { background: #f6f6f6; border: 1px solid #ddd; padding: .6em 1.2em; }
nav.toc ul { margin: .2em 0; padding-left: 1.2em; } nav.toc li.h3 { margin-left: 1.2em; font-size: 95%; }
.table-wrap { overflow-x: auto; margin: .8em 0; }
table { border-collapse: collapse; font-size: 88%; }
th, td { border: 1px solid #ccc; padding: .25em .5em; vertical-align: top; text-align: left; }
th { background: #eef2f6; position: sticky; top: 0; } tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 92%; color: #333; margin-top: .4em; }
code { background: #f2f2f2; padding: 0 .2em; border-radius: 3px; font-size: 92%; }
pre { background: #f2f2f2; padding: .6em; overflow-x: auto; } .missing { color: #a00; }
"""


def _inline(text: str) -> str:
    """Inline Markdown of one line: ``code`` first (its content literal), then **bold** and *emphasis*."""
    out, pos = [], 0
    for m in re.finditer(r"`([^`]*)`", text):
        out.append(_emph(html.escape(text[pos:m.start()], quote=False)))
        out.append(f"<code>{html.escape(m.group(1), quote=False)}</code>")
        pos = m.end()
    out.append(_emph(html.escape(text[pos:], quote=False)))
    return "".join(out)


def _emph(s: str) -> str:
    s = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", s)
    return re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", s)


def _cells(row: str) -> List[str]:
    """The cells of a pipe-table row (``\\|`` is a literal bar)."""
    row = row.strip()
    if row.startswith("|"):
        row = row[1:]
    if row.endswith("|") and not row.endswith("\\|"):
        row = row[:-1]
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", row)]


def _slug(text: str, used: dict) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", re.sub(r"<[^>]+>", "", text).lower()).strip("-") or "section"
    used[base] = used.get(base, 0) + 1
    return base if used[base] == 1 else f"{base}-{used[base]}"


def _image(alt: str, src: str, base_dir: Path) -> str:
    p = base_dir / src
    if "/" in src or src.startswith(".") or not p.is_file():
        return f'<p class="missing">[figure not found: {html.escape(src)}]</p>'
    data = base64.b64encode(p.read_bytes()).decode("ascii")
    kind = "svg+xml" if src.lower().endswith(".svg") else "png"
    return f'<img src="data:image/{kind};base64,{data}" alt="{html.escape(alt)}">'


def markdown_to_html(md: str, base_dir, title: str = "navexp report") -> str:
    """The whole HTML page of the Markdown ``md``, its images read from ``base_dir`` and embedded."""
    base_dir = Path(base_dir)
    lines = md.split("\n")
    body: List[str] = []
    toc: List[Tuple[int, str, str]] = []
    used: dict = {}
    i = 0
    para: List[str] = []

    def flush():
        if para:
            body.append("<p>" + " ".join(_inline(x) for x in para) + "</p>")
            para.clear()

    while i < len(lines):
        ln = lines[i]
        st = ln.strip()
        if not st:
            flush()
            i += 1
            continue
        if st.startswith("```"):
            flush()
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            body.append("<pre><code>" + html.escape("\n".join(lines[i + 1:j]), quote=False) + "</code></pre>")
            i = j + 1
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", st)
        if m:
            flush()
            level, text = len(m.group(1)), _inline(m.group(2).strip())
            anchor = _slug(text, used)
            if level in (2, 3):
                toc.append((level, anchor, text))
            body.append(f'<h{level} id="{anchor}">{text}</h{level}>')
            i += 1
            continue
        m = _IMAGE.match(st)
        if m:
            flush()
            img = _image(m.group(1), m.group(2), base_dir)
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            cap = ""
            if j < len(lines) and _CAPTION.match(lines[j].strip()):
                k = j
                capl = []
                while k < len(lines) and lines[k].strip():
                    capl.append(lines[k].strip())
                    k += 1
                cap = "<figcaption>" + " ".join(_inline(x) for x in capl) + "</figcaption>"
                i = k
            else:
                i += 1
            body.append(f"<figure>{img}{cap}</figure>")
            continue
        if st.startswith("|") and i + 1 < len(lines) and re.match(r"^\|(\s*:?-+:?\s*\|)+\s*$", lines[i + 1].strip()):
            flush()
            head = _cells(st)
            rows = []
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                rows.append(_cells(lines[j]))
                j += 1
            t = ["<div class=\"table-wrap\"><table><thead><tr>"
                 + "".join(f"<th>{_inline(h)}</th>" for h in head) + "</tr></thead><tbody>"]
            t += ["<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in rows]
            t.append("</tbody></table></div>")
            body.append("".join(t))
            i = j
            continue
        if re.match(r"^[-*]\s+", st):
            flush()
            items = []
            while i < len(lines) and re.match(r"^\s*[-*]\s+", lines[i]):
                items.append(re.sub(r"^\s*[-*]\s+", "", lines[i]))
                i += 1
            body.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in items) + "</ul>")
            continue
        para.append(st)
        i += 1
    flush()
    nav = ""
    if toc:
        nav = ('<nav class="toc"><strong>Contents</strong><ul>'
               + "".join(f'<li class="h{lv}"><a href="#{a}">{t}</a></li>' for lv, a, t in toc) + "</ul></nav>")
    # the TOC goes after the page's first heading (the report's title) when there is one
    if body and body[0].startswith("<h1"):
        body.insert(1, nav)
    else:
        body.insert(0, nav)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")


def write_html(report_md, out=None) -> Path:
    """Write the HTML of ``report_md`` (its figures beside it) to ``out`` (default: ``report.html`` beside it),
    atomically: a temporary file in the same folder, then renamed over the old one."""
    report_md = Path(report_md)
    out = Path(out) if out is not None else report_md.with_suffix(".html")
    page = markdown_to_html(report_md.read_text(), report_md.parent)
    fd, tmp = tempfile.mkstemp(prefix=".report-html-", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(page)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # as an ordinary new file (mkstemp's is 0600)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
