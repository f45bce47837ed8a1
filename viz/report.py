"""Self-contained HTML report: tables from dicts, embedded matplotlib figures.

The case-study pipeline builds a list of :class:`Section` objects, each a
heading and a list of items, and calls :func:`write_report`::

    from viz import report as R
    sections = [
        R.Section("Designs", [R.Table(results_by_design, caption="Table 4.1")]),
        R.Section("Time responses", [
            R.time_plot(t, {"nominal": e0, "IROD": e2}, ylabel="height error [m]"),
            R.bode_plot({"nominal": L0, "IROD": L2}),
        ]),
    ]
    R.write_report(out_dir / "report.html", "Harvester", sections)

Items of a section are ``str`` (a paragraph, HTML-escaped), :class:`Table`,
:class:`Figure` or a ``matplotlib.figure.Figure``. Figures are rendered with
the Agg canvas (no pyplot, no global state) and embedded as base64 PNG, so
the file opens anywhere with no other files and no network. The page marks
``<body data-images-ok="k/n">`` once its images have decoded (used by the
browser test).

Figure helpers: :func:`time_plot`, :func:`tracking_plot`, :func:`sensitivity_plot`,
:func:`gamma_plot`, :func:`bode_plot` (defined in :mod:`viz.plots`, the
items in :mod:`viz.items`; all re-exported here).
"""

from __future__ import annotations

import html
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from viz._files import write_text_atomic
from viz.errors import VizInputError
from viz.items import Figure, Section, Table, _union_keys
from viz.plots import (
    bode_plot,
    frequency_response,
    gamma_plot,
    sensitivity_plot,
    time_plot,
    tracking_plot,
)

__all__ = [
    "Section",
    "Table",
    "Figure",
    "write_report",
    "render_report",
    "comparison_table",
    "frequency_response",
    "time_plot",
    "tracking_plot",
    "sensitivity_plot",
    "gamma_plot",
    "bode_plot",
]


#: Style of the report page.
_CSS = """
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 24px auto; max-width: 1000px;
       padding: 0 16px; color: #1b1b1b; line-height: 1.45; }
h1 { font-size: 1.7em; margin-bottom: 0.2em; }
h2 { font-size: 1.3em; border-bottom: 1px solid #ccc; padding-bottom: 3px; margin-top: 1.6em; }
nav ol { margin-top: 0.3em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
caption { text-align: left; font-weight: bold; padding-bottom: 4px; }
th, td { border: 1px solid #c8c8c8; padding: 3px 8px; }
thead th { background: #eef1f5; }
tbody th { text-align: left; background: #f7f8fa; }
td.num { text-align: right; font-family: "DejaVu Sans Mono", monospace; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #e2e2e2; }
figcaption { font-size: 0.9em; color: #444; }
footer { margin-top: 3em; font-size: 0.8em; color: #777; }
"""

#: Marks <body data-images-ok="k/n"> once the page has loaded: k of n images decoded.
_IMAGE_CHECK = """
<script>
(function () {
  function check() {
    var imgs = document.images, ok = 0;
    for (var i = 0; i < imgs.length; i++)
      if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++;
    document.body.setAttribute("data-images-ok", ok + "/" + imgs.length);
  }
  window.addEventListener("load", check);
})();
</script>
"""


def comparison_table(
    ours: Mapping[str, Mapping[str, object]],
    reference: Mapping[str, Mapping[str, object]],
    *,
    ours_name: str = "ours",
    reference_name: str = "thesis",
    caption: str = "",
    index_name: str = "design",
    float_format: str = "{:.4g}",
) -> Table:
    """Our figures beside a reference table (e.g. the thesis's Table 4.1).

    Parameters
    ----------
    ours, reference : dict design -> {metric: value}
        Rows are the designs of ``ours`` (then any only in ``reference``);
        each metric of either gets two columns, ``"<metric> (ours)"`` and
        ``"<metric> (thesis)"``; a value missing on one side shows as a dash.
    ours_name, reference_name : str
        Column suffixes naming the two sources.
    caption : str
        Caption above the table.
    index_name : str
        Heading of the design column.
    float_format : str
        Format of numeric cells.
    """
    if not (isinstance(ours, Mapping) and isinstance(reference, Mapping)):
        raise VizInputError("comparison_table takes two dicts design -> {metric: value}")
    designs = list(ours) + [d for d in reference if d not in ours]
    metrics = _union_keys([*(ours.get(d, {}) for d in designs),
                           *(reference.get(d, {}) for d in designs)])
    rows = {}
    for d in designs:
        a, b = ours.get(d, {}), reference.get(d, {})
        row = {}
        for m in metrics:
            row[f"{m} ({ours_name})"] = a.get(m)
            row[f"{m} ({reference_name})"] = b.get(m)
        rows[d] = row
    return Table(rows, caption=caption, float_format=float_format, index_name=index_name)


def render_report(title: str, sections, *, intro: str = "", footer: str = "") -> str:
    """The report as an HTML string; see :func:`write_report`.

    Parameters
    ----------
    title : str
        Page title.
    sections : sequence of Section
        The report's sections, in order.
    intro : str
        Paragraph under the title.
    footer : str
        Paragraph at the end.
    """
    secs = _normalize_sections(sections)
    body = [f"<h1>{html.escape(title)}</h1>"]
    if intro:
        body.append(_item_html(intro))
    if len(secs) > 1:
        body.append("<nav><ol>" + "".join(
            f'<li><a href="#s{i}">{html.escape(s.heading)}</a></li>' for i, s in enumerate(secs)
        ) + "</ol></nav>")
    for i, s in enumerate(secs):
        body.append(f'<section id="s{i}"><h2>{html.escape(s.heading)}</h2>')
        body.extend(_item_html(it) for it in s.items)
        body.append("</section>")
    body.append(f"<footer>{html.escape(footer or 'Generated by irod_mb (viz.report).')}</footer>")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        + "\n".join(body) + _IMAGE_CHECK + "</body>\n</html>\n"
    )


def write_report(
    path: str | os.PathLike,
    title: str,
    sections: Sequence[Section] | Mapping[str, Sequence[object]],
    *,
    intro: str = "",
    footer: str = "",
) -> Path:
    """Write a self-contained HTML report.

    Parameters
    ----------
    path : path
        Output file; if it is an existing directory, ``report.html`` inside
        it. Written atomically (no partial file on error); parents created.
    title : str
        Page title and top heading.
    sections : sequence of Section, or mapping heading -> items
        The content, in order (a table of contents is added for 2+ sections).
    intro, footer : str
        Paragraph under the title; footer line.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    VizInputError
        An item that is not a paragraph, Table or Figure; malformed table data.
    """
    out = Path(path)
    if out.is_dir():
        out = out / "report.html"
    return write_text_atomic(out, render_report(title, sections, intro=intro, footer=footer))


def _item_html(item) -> str:
    if isinstance(item, str):
        return "".join(f"<p>{html.escape(p.strip())}</p>" for p in item.split("\n\n") if p.strip())
    if isinstance(item, (Table, Figure)):
        return item.to_html()
    if hasattr(item, "savefig"):
        return Figure(item).to_html()
    raise VizInputError(
        f"report item of type {type(item).__name__} is not a str, Table, Figure or "
        "matplotlib Figure"
    )


def _normalize_sections(sections) -> list[Section]:
    if isinstance(sections, Mapping):
        sections = [Section(k, v) for k, v in sections.items()]
    if isinstance(sections, Section):
        sections = [sections]
    out = []
    for s in sections:
        if not isinstance(s, Section):
            raise VizInputError(
                f"sections must be Section objects (or a dict heading -> items), got "
                f"{type(s).__name__}"
            )
        items = s.items
        if isinstance(items, (str, Table, Figure)) or hasattr(items, "savefig"):
            items = [items]
        out.append(Section(str(s.heading), list(items)))
    return out
