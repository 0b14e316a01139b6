"""Render a report's blocks as Markdown or as one HTML page, with the same content.

A block is a tuple ``(kind, *args)``: ``("h1", text)``, ``("h2", text)``, ``("p", text)``,
``("ul", [items])``, ``("table", header, cells)``, ``("img", relative_path, alt)``. Text
uses a little Markdown inline markup (code spans, bold, italics, links), which the HTML
renderer converts; the page carries its style inline and needs nothing else.
"""

from __future__ import annotations

import html
import re
from pathlib import Path


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _inline_html(text: str) -> str:
    """The Markdown inline markup the report uses (code, bold, italics, links) as HTML."""
    out = []
    # Odd parts are code spans: escaped, never marked up.
    for i, part in enumerate(re.split(r"(`[^`]+`)", text)):
        if i % 2:
            out.append(f"<code>{html.escape(part[1:-1], quote=False)}</code>")
            continue
        part = html.escape(part, quote=False)
        part = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", part)
        part = re.sub(r"(?<![*\w])\*(?![\s*])([^*]+?)(?<!\s)\*(?![*\w])", r"<i>\1</i>", part)
        out.append(re.sub(r"\[(.+?)\]\((.+?)\)", r'<a href="\2">\1</a>', part))
    return "".join(out)


def render_markdown(blocks: list[tuple]) -> str:
    """Blocks (kind, ...) to Markdown: h1, h2, p, ul, table (header, cells), img (path, alt)."""
    out = []
    for kind, *args in blocks:
        if kind in ("h1", "h2"):
            out.append(("#" if kind == "h1" else "##") + " " + args[0])
        elif kind == "p":
            out.append(args[0])
        elif kind == "ul":
            out.append("\n".join(f"- {item}" for item in args[0]))
        elif kind == "table":
            header, cells = args
            lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(_md_cell(c) for c in line) + " |" for line in cells]
            out.append("\n".join(lines))
        elif kind == "img":
            out.append(f"![{args[1]}]({args[0]})")
    return "\n\n".join(out) + "\n"


_STYLE = (
    "body{font-family:sans-serif;max-width:1400px;margin:1em auto;padding:0 1em}"
    "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;"
    "padding:3px 6px;text-align:right}td{white-space:nowrap}td:nth-child(-n+3),th{text-align:left}"
    "tr:nth-child(even){background:#f5f5f5}img{max-width:100%}"
)


def render_html(blocks: list[tuple], title: str) -> str:
    """The same blocks as :func:`render_markdown`, as one HTML page (inline style only)."""
    out = [
        "<!DOCTYPE html>",
        f'<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>',
        f"<style>{_STYLE}</style></head><body>",
    ]
    for kind, *args in blocks:
        if kind in ("h1", "h2"):
            out.append(f"<{kind}>{_inline_html(args[0])}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{_inline_html(args[0])}</p>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in args[0]) + "</ul>")
        elif kind == "table":
            header, cells = args
            out.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header))
            for line in cells:
                out.append("<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in line) + "</tr>")
            out.append("</table>")
        elif kind == "img":
            out.append(f'<p><img src="{html.escape(args[0])}" alt="{html.escape(args[1])}"></p>')
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_pages(out: Path, blocks: list[tuple], title: str, plots: dict) -> dict[str, Path]:
    """Write ``blocks`` as ``out/report.md`` and ``out/report.html`` (titled ``title``).

    Returns the written paths by name, the pages and then ``plots``.
    """
    md, page = out / "report.md", out / "report.html"
    md.write_text(render_markdown(blocks))
    page.write_text(render_html(blocks, title))
    return {"report.md": md, "report.html": page, **plots}


__all__ = [
    "write_pages",
    "render_html",
    "render_markdown",
]
