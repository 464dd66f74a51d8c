"""A :class:`~poise.report.model.Report` as one self-contained HTML page.

Standard library only (:class:`string.Template`, :func:`html.escape`). The page has its style
inline and its figures as ``data:`` URIs: no script, no font, no stylesheet, nothing fetched
from the network, so it opens offline and can be mailed as one file.
"""

from __future__ import annotations

import math
from html import escape
from pathlib import Path
from string import Template

from poise.report.model import Comparison, Figure, Report, Section, Table

__all__ = ["render_html", "write_html"]

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1d2330;
background:#fafbfc;line-height:1.45}
main{max-width:1040px;margin:0 auto;padding:1.5rem 1.5rem 4rem}
h1{font-size:1.7rem;margin:.2rem 0 .4rem}h2{font-size:1.3rem;margin-top:2.6rem;
border-bottom:2px solid #d8dde6;padding-bottom:.25rem}h3{font-size:1.05rem;margin:1.6rem 0 .4rem}
p.meta{color:#5a6475;font-size:.9rem}nav ol{columns:2;font-size:.95rem}
figure{margin:1rem 0 1.6rem;background:#fff;border:1px solid #e1e5ec;border-radius:6px;
padding:.6rem .8rem}figure img{max-width:100%;height:auto;display:block;margin:0 auto}
figcaption{font-size:.9rem;color:#333c4d;margin-top:.4rem}
code{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;font-size:.85rem;
background:#eef1f6;padding:.05rem .3rem;border-radius:3px}
.cmd{font-size:.85rem;color:#4a5466;margin-top:.3rem}
table{border-collapse:collapse;margin:.6rem 0 1rem;font-size:.88rem;background:#fff}
th,td{border:1px solid #d8dde6;padding:.25rem .5rem;text-align:left;vertical-align:top}
th{background:#eef1f6}td.n{text-align:right;white-space:nowrap}
.wide{overflow-x:auto}.good{color:#17703a}.off{color:#a1421b}.na{color:#777}
.note{background:#fff8e6;border-left:4px solid #e6b422;padding:.5rem .8rem;font-size:.92rem}
"""

_PAGE = Template("""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>$title</title>
<style>$css</style>
</head>
<body>
<main>
<h1>$title</h1>
<p class="meta">$meta</p>
<p>Every figure and number below was computed by poise when this file was made, from
simulations with exact truth (the thesis's prototype as poise's presets and digital twin);
each says how to reproduce it. Degrees and °/s are display units; poise computes in SI.</p>
<nav><h2 id="contents">Contents</h2><ol>$toc</ol></nav>
<section id="numbers"><h2>The thesis's numbers beside poise's</h2>
$numbers
</section>
<section id="figures"><h2>Reproduced figures and tables</h2>
<p>$reproduced</p>
$missing
</section>
$sections
</main>
</body>
</html>
""")


def _e(text: object) -> str:
    return escape(str(text), quote=True)


def _comparison_rows(comps: list[Comparison]) -> str:
    rows = []
    for c in comps:
        rel = c.relative_difference
        if math.isfinite(rel):
            cls = "good" if abs(rel) <= 0.05 else "off"
            diff = f'<td class="n {cls}">{100 * rel:+.1f} %</td>'
        else:
            diff = '<td class="na">—</td>'
        rows.append(
            f'<tr><td>{_e(c.quantity)}</td><td>{_e(c.where)}</td><td class="n">'
            f'{_e(c.format(c.thesis))}</td><td class="n">{_e(c.format(c.poise))}</td>{diff}'
            f"<td>{_e(c.note)}</td></tr>"
        )
    head = ("<tr><th>quantity</th><th>where in the thesis</th><th>thesis value</th><th>poise</th>"
            "<th>difference</th><th>how poise measured it</th></tr>")  # fmt: skip
    return f'<div class="wide"><table>{head}{"".join(rows)}</table></div>'


def _figure(f: Figure) -> str:
    cmd = f'<div class="cmd">Reproduce: <code>{_e(f.command)}</code></div>' if f.command else ""
    return (
        f'<figure id="{_e(_anchor(f.label))}"><img src="{f.image}" alt="{_e(f.label)}: '
        f'{_e(f.title)}"><figcaption><b>{_e(f.label)}.</b> {_e(f.title)}. {_e(f.caption)}'
        f"</figcaption>{cmd}</figure>"
    )


def _table(t: Table) -> str:
    head = "".join(f"<th>{_e(c)}</th>" for c in t.columns)
    body = "".join("<tr>" + "".join(_cell(c) for c in r) + "</tr>" for r in t.rows)
    cmd = f'<div class="cmd">Reproduce: <code>{_e(t.command)}</code></div>' if t.command else ""
    return (
        f'<h3 id="{_e(_anchor(t.label))}">{_e(t.label)}: {_e(t.title)}</h3>'
        f'<div class="wide"><table><tr>{head}</tr>{body}</table></div>'
        f"<p>{_e(t.caption)}</p>{cmd}"
    )


def _cell(text: str) -> str:
    numeric = text[:1].isdigit() or (text[:1] in "-+−#" and text[1:2].isdigit())
    return f'<td class="n">{_e(text)}</td>' if numeric else f"<td>{_e(text)}</td>"


def _anchor(label: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in label.lower()).strip("-")


def _section(s: Section) -> str:
    parts = [f'<section id="{_e(s.key)}"><h2>{_e(s.title)}</h2><p>{_e(s.intro)}</p>']
    if s.comparisons:
        parts.append(_comparison_rows(s.comparisons))
    parts += [_figure(f) for f in s.figures]
    parts += [_table(t) for t in s.tables]
    parts += [f'<p class="note">{_e(n)}</p>' for n in s.notes]
    parts.append(f'<p class="meta">Computed in {s.seconds:.1f} s.</p></section>')
    return "\n".join(parts)


def render_html(report: Report) -> str:
    """The report as an HTML document (a string).

    Parameters
    ----------
    report : Report

    Returns
    -------
    str
        A complete ``<!DOCTYPE html>`` page, self-contained.
    """
    m = report.meta
    meta = (
        f"poise {m.get('poise_version', '?')} · {m.get('created', '')} · "
        f"made by <code>{_e(m.get('command', 'poise report'))}</code> in "
        f"{m.get('seconds', math.nan):.1f} s" + (" · quick mode" if m.get("quick") else "")
    )
    toc = "".join(f'<li><a href="#{_e(s.key)}">{_e(s.title)}</a></li>' for s in report.sections)
    comps = report.comparisons()
    numbers = _comparison_rows(comps) if comps else "<p>No section with numbers was computed.</p>"
    rep = report.reproduced()
    missing = "".join(f"<li>{_e(a)}: {_e(b)}</li>" for a, b in report.not_reproduced)
    return _PAGE.substitute(
        title=_e(report.title),
        css=_CSS,
        meta=meta,
        toc=toc,
        numbers=numbers,
        reproduced=_e(", ".join(rep) if rep else "none in this run"),
        missing=f"<p>Not redrawn:</p><ul>{missing}</ul>" if missing else "",
        sections="\n".join(_section(s) for s in report.sections),
    )


def write_html(report: Report, path: str | Path) -> Path:
    """Write the report to ``path`` (parent directories created; replaced atomically).

    Parameters
    ----------
    report : Report
    path : str or Path
        The ``.html`` file.

    Returns
    -------
    Path
        The written file.
    """
    from poise.io._atomic import atomic_write_text

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(p, render_html(report))
    return p
