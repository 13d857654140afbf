"""The batch's summaries: the table printed at the end and OUT_DIR/batch_report.html, both from manifest entries."""

from __future__ import annotations

import html

BATCH_REPORT = "batch_report.html"


def fmt_s(s: float) -> str:
    """Seconds as MM:SS, or H:MM:SS from an hour on."""
    s = max(int(s), 0)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


# (summary key, column label, factor, format): the headline artifacts, before -> after
COLUMNS = (("self_penetration_max_m", "self-pen max cm", 100.0, ".2f"),
           ("ground_penetration_mm", "ground pen mm", 1.0, ".1f"),
           ("floating_mm", "float mm", 1.0, ".1f"),
           ("foot_skate_m_s", "skate m/s", 1.0, ".3f"),
           ("jitter_m_s2", "jitter m/s²", 1.0, ".2f"))


def _before_after(entry: dict, key: str, k: float, spec: str) -> str:
    b = (entry.get("before") or {}).get(key)
    a = (entry.get("after") or {}).get(key)
    f = lambda v: "n/a" if v is None else format(v * k, spec)  # noqa: E731
    return f"{f(b)} → {f(a)}" if entry.get("status") == "done" else ""


def _note(entry: dict) -> str:
    if entry["status"] != "done":
        return entry.get("error") or ""
    notes = ["skipped (done earlier)"] if entry.get("skipped") else []
    if entry.get("resumed"):
        notes.append("resumed from checkpoint")
    if entry.get("preview"):
        notes.append("PREVIEW")
    lost = entry.get("lost_at_frame")
    notes.append("played whole clip" if lost is None else f"lost at frame {lost}")
    return "; ".join(notes)


def summary_rows(entries: dict) -> list[tuple[str, ...]]:
    """Header + one row per clip: clip, status, attempts, wall s, before -> after per COLUMNS, note."""
    rows = [("clip", "status", "tries", "wall s", *(c[1] for c in COLUMNS), "note")]
    for name, e in entries.items():
        wall = e.get("wall_seconds")
        rows.append((name, e["status"], str(e.get("attempts", "")), "" if wall is None else f"{wall:.0f}",
                     *(_before_after(e, key, k, spec) for key, _, k, spec in COLUMNS), _note(e)))
    return rows


def summary_table(entries: dict) -> str:
    rows = summary_rows(entries)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 24px; color: #222; }
table { border-collapse: collapse; } th, td { padding: 4px 10px; border-bottom: 1px solid #ddd; text-align: left; }
tr.failed td { color: #c2185b; } td.num { text-align: right; white-space: nowrap; } th, a { white-space: nowrap; }
"""


def batch_report_html(entries: dict, wall_seconds: float) -> str:
    """One self-contained page: totals, then a row per clip with links to its report page, refined clip and review
    stage (relative to OUT_DIR)."""
    e = html.escape
    done = sum(1 for x in entries.values() if x["status"] == "done")
    failed = len(entries) - done
    rows = summary_rows(entries)
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           "<title>warpclean batch report</title>", f"<style>{_CSS}</style>", "</head>", "<body>",
           "<h1>warpclean batch report</h1>",
           f"<p>{len(entries)} clips: {done} done, {failed} failed; this run took {fmt_s(wall_seconds)}.</p>",
           "<table>", "<tr>" + "".join(f"<th>{e(h)}</th>" for h in rows[0]) + "<th>files</th></tr>"]
    for (name, entry), row in zip(entries.items(), rows[1:]):
        links = [f'<a href="{e(entry[k])}">{label}</a>' for k, label in
                 (("report", "report"), ("refined", "refined clip"), ("review", "review stage"),
                  ("result", "result.json")) if entry.get(k)]
        cells = [f"<td>{e(row[0])}</td>", f"<td>{e(row[1])}</td>"]
        cells += [f'<td class="num">{e(c)}</td>' for c in row[2:-1]] + [f"<td>{e(row[-1])}</td>"]
        cls = "" if entry["status"] == "done" else ' class="failed"'
        out.append(f"<tr{cls}>" + "".join(cells) + f"<td>{' · '.join(links)}</td></tr>")
    out += ["</table>", "</body>", "</html>"]
    return "\n".join(out) + "\n"
