"""``report.html``: ``report.md`` as one self-contained HTML page.

The page is the Markdown report's text (one source for both), converted here for
the subset :mod:`.markdown` writes (headings, paragraphs, tables, lists, a block
quote; bold, code, links, ``\\*``), with a contents list of the sections, an
inline style sheet and every figure the report links (``figures/*.png``) embedded
as a base64 ``data:`` URI under a fold of its own: the file can be mailed or
opened anywhere, nothing beside it needed.  Standard library only.
"""
from __future__ import annotations

import base64
import html
import re
from pathlib import Path

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 88em;
       padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; } h3 { margin-top: 1.5em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } tr:nth-child(even) td { background: #fafafa; }
td.fail { background: #fde2e2 !important; }
blockquote { border-left: 4px solid #d9534f; margin: 1em 0; padding: 0.3em 1em; background: #fff4f4; }
code { background: #f4f4f4; padding: 0 0.2em; }
nav ul { columns: 2; } details { margin: 0.2em 0; } summary { cursor: pointer; }
details img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
"""

_INLINE = re.compile(r"(\*\*(?P<bold>.+?)\*\*)|(`(?P<code>[^`]+)`)|(\[(?P<text>[^\]]+)\]\((?P<href>[^)]+)\))"
                     r"|(?P<star>\\\*)")


def _escape(text: str) -> str:
    """``text`` escaped, a number's `` %`` (``+0.4 %``) kept on its line (no break
    before the sign in a narrow table column)."""
    return html.escape(text).replace(" %", "&nbsp;%")


def _inline(text: str) -> str:
    """Bold, code, links and ``\\*`` of one line of Markdown, the rest escaped."""
    out, pos = [], 0
    for m in _INLINE.finditer(text):
        out.append(_escape(text[pos:m.start()]))
        if m.group("bold") is not None:
            out.append(f"<strong>{_inline(m.group('bold'))}</strong>")
        elif m.group("code") is not None:
            out.append(f"<code>{html.escape(m.group('code'))}</code>")
        elif m.group("text") is not None:
            out.append(f'<a href="{html.escape(m.group("href"), quote=True)}">{html.escape(m.group("text"))}</a>')
        else:
            out.append("*")
        pos = m.end()
    return "".join(out) + _escape(text[pos:])


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table(lines: list[str]) -> str:
    head, body = _cells(lines[0]), [_cells(x) for x in lines[2:]]
    rows = ["<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr>"]
    for cells in body:
        rows.append("<tr>" + "".join(
            f'<td class="fail">{_inline(c)}</td>' if "**FAIL**" in c or "**differs**" in c else f"<td>{_inline(c)}</td>"
            for c in cells) + "</tr>")
    return "<table>\n" + "\n".join(rows) + "\n</table>"


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _figure_item(text: str, base: Path) -> str | None:
    """A list item linking a PNG of ``base`` as a fold holding the image itself."""
    m = re.match(r"\[(?P<name>[^\]]+)\]\((?P<href>[^)]+\.png)\)(?P<rest>.*)", text)
    if m is None or not (base / m.group("href")).is_file():
        return None
    data = base64.b64encode((base / m.group("href")).read_bytes()).decode("ascii")
    return (f"<details><summary><strong>{html.escape(m.group('name'))}</strong>{_inline(m.group('rest'))}"
            f'</summary><img alt="{html.escape(m.group("name"), quote=True)}" '
            f'src="data:image/png;base64,{data}"></details>')


def _blocks(lines: list[str]):
    """The Markdown's blocks: (kind, lines) with kind table, list, quote, heading, para."""
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
            continue
        if line.startswith("#"):
            yield "heading", [line]
            i += 1
            continue
        kind = ("table" if line.startswith("|") else "list" if line.startswith("- ")
                else "quote" if line.startswith(">") else "para")
        block = []
        while i < len(lines) and lines[i].strip() and not lines[i].startswith("#"):
            nxt = ("table" if lines[i].startswith("|") else "list" if lines[i].startswith("- ")
                   else "quote" if lines[i].startswith(">") else "para")
            if nxt != kind:
                break
            block.append(lines[i])
            i += 1
        yield kind, block


def markdown_to_html(text: str, base: str | Path, title: str = "report") -> str:
    """The HTML page of the report's Markdown ``text``; figures linked relative to
    ``base`` are embedded."""
    base = Path(base)
    body, toc = [], []
    for kind, block in _blocks(text.splitlines()):
        if kind == "heading":
            level = len(block[0]) - len(block[0].lstrip("#"))
            words = block[0].lstrip("#").strip()
            anchor = _slug(words)
            if level == 2:
                toc.append(f'<li><a href="#{anchor}">{html.escape(words)}</a></li>')
            body.append(f'<h{level} id="{anchor}">{_inline(words)}</h{level}>')
        elif kind == "table":
            body.append(_table(block))
        elif kind == "list":
            items = [_figure_item(x[2:], base) or f"<li>{_inline(x[2:])}</li>" for x in block]
            figures = [x for x in items if x.startswith("<details>")]
            lists = [x for x in items if not x.startswith("<details>")]
            body += figures + (["<ul>\n" + "\n".join(lists) + "\n</ul>"] if lists else [])
        elif kind == "quote":
            body.append("<blockquote><p>" + " ".join(_inline(x.lstrip("> ")) for x in block) + "</p></blockquote>")
        else:
            body.append("<p>" + "<br>\n".join(_inline(x) for x in block) + "</p>")
    if body and body[0].startswith("<h1"):
        body.insert(1, "<nav><ul>\n" + "\n".join(toc) + "\n</ul></nav>")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")


def write_html(markdown_text: str, out: str | Path, title: str = "report") -> Path:
    """``out`` (``report.html``) from the report's Markdown, figures relative to its folder."""
    out = Path(out)
    out.write_text(markdown_to_html(markdown_text, out.parent, title), encoding="utf-8")
    return out
