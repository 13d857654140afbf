"""report.html: one self-contained page (images embedded as data: URIs, inline CSS, no network), so it can be
mailed or attached to a review ticket as a single file.

The page marks itself once loaded: `<body data-images-loaded="N">`, N the images that decoded (a check for tests
and for anyone wondering whether the embedded pictures survived a copy).
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

_MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 24px auto; max-width: 1180px;
       color: #222; }
h1 { font-size: 1.4em; } h2 { font-size: 1.1em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 8px 0; }
th, td { padding: 4px 10px; border-bottom: 1px solid #ddd; text-align: right; }
th:first-child, td:first-child { text-align: left; }
td.better { color: #00806f; font-weight: 600; } td.worse { color: #c2185b; font-weight: 600; }
dl.info { display: grid; grid-template-columns: max-content auto; gap: 2px 14px; }
dl.info dt { font-weight: 600; } dl.info dd { margin: 0; }
figure { margin: 12px 0 22px; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { color: #555; font-size: 0.9em; }
.swatch { display: inline-block; width: 0.9em; height: 0.9em; vertical-align: middle; border-radius: 2px; }
"""

_SCRIPT = """
window.addEventListener("load", function () {
  var ok = Array.prototype.filter.call(document.images, function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-images-loaded", String(ok.length));
});
"""


def data_uri(path: Path) -> str:
    mime = _MIME.get(Path(path).suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(Path(path).read_bytes()).decode('ascii')}"


def _change_class(pct: str) -> str:
    # every summary metric is better when lower, except the root heights, which are context
    if not pct.endswith("%"):
        return ""
    value = float(pct.rstrip("%"))
    return "better" if value < 0 else "worse" if value > 0 else ""


def report_html(title: str, info: list[tuple[str, str]], rows: list[tuple[str, str, str, str, str]],
                images: list[tuple[str, Path]],
                tables: list[tuple[str, str, list[str], list[list[str]]]] = ()) -> str:
    """The page: title, info (label, text), the before/after table (metric, unit, raw, refined, change %), further
    tables (heading, element id, column names, rows of text), and the images (caption, file) embedded in order."""
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{e(title)}</title>", f"<style>{_CSS}</style>", f"<script>{_SCRIPT}</script>", "</head>",
           "<body>", f"<h1>{e(title)}</h1>",
           '<p><span class="swatch" style="background:#ff69b5"></span> raw &nbsp; '
           '<span class="swatch" style="background:#009999"></span> refined</p>', '<dl class="info">']
    out += [f"<dt>{e(k)}</dt><dd>{e(v)}</dd>" for k, v in info]
    out += ["</dl>", "<h2>Before / after</h2>", '<table id="before-after">',
            "<thead><tr><th>metric</th><th>unit</th><th>raw</th><th>refined</th><th>change</th></tr></thead>",
            "<tbody>"]
    for metric, unit, a, b, pct in rows:
        context = metric.startswith("root height")
        cls = "" if context else _change_class(pct)
        out.append(f"<tr><td>{e(metric)}</td><td>{e(unit)}</td><td>{e(a)}</td><td>{e(b)}</td>"
                   f'<td class="{cls}">{e(pct)}</td></tr>')
    out += ["</tbody>", "</table>"]
    for heading, table_id, columns, body in tables:
        out += [f"<h2>{e(heading)}</h2>", f'<table id="{e(table_id)}">',
                "<thead><tr>" + "".join(f"<th>{e(c)}</th>" for c in columns) + "</tr></thead>", "<tbody>"]
        out += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>" for row in body]
        out += ["</tbody>", "</table>"]
    for caption, path in images:
        out += ["<figure>", f'<img src="{data_uri(path)}" alt="{e(caption)}">',
                f"<figcaption>{e(caption)}</figcaption>", "</figure>"]
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"
