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

Figure helpers: :func:`time_plot`, :func:`sensitivity_plot`,
:func:`gamma_plot`, :func:`bode_plot` (frequency response computed here as
``C (j w I - A)^{-1} B + D``; singular values for MIMO loops).
"""

from __future__ import annotations

import base64
import html
import io
import math
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from viz._files import write_text_atomic
from viz.errors import VizInputError

__all__ = [
    "Section",
    "Table",
    "Figure",
    "write_report",
    "render_report",
    "comparison_table",
    "frequency_response",
    "time_plot",
    "sensitivity_plot",
    "gamma_plot",
    "bode_plot",
]

#: Default figure size [in] and resolution [dots per inch].
FIGSIZE = (7.0, 3.6)
DPI = 110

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


@dataclass
class Table:
    """A table built from dicts.

    Parameters
    ----------
    data : mapping or sequence of mappings
        * ``{row: {column: value}}`` -- one row per outer key (first column
          headed ``index_name``);
        * ``[{column: value}, ...]`` -- one row per mapping;
        * ``{key: value}`` with scalar values -- a two-column key/value table.
        Columns are the union of keys, in first-seen order; missing cells
        show as an em dash.
    caption : str
        Shown above the table.
    float_format : str
        Format of real numbers (default ``"{:.4g}"``).
    index_name : str
        Heading of the row-name column for nested mappings.
    """

    data: Mapping | Sequence[Mapping]
    caption: str = ""
    float_format: str = "{:.4g}"
    index_name: str = ""

    def rows(self) -> tuple[list[str], list[list[object]]]:
        """Column headings and rows of raw cell values."""
        d = self.data
        if isinstance(d, Mapping):
            if len(d) and all(isinstance(v, Mapping) for v in d.values()):
                cols = _union_keys(d.values())
                return [self.index_name] + cols, [[k] + [v.get(c, None) for c in cols]
                                                  for k, v in d.items()]
            if any(isinstance(v, Mapping) for v in d.values()):
                raise VizInputError(
                    "Table data mixes nested dicts and scalars; give {row: {col: value}} "
                    "or {key: value}"
                )
            return ["", "value"], [[k, v] for k, v in d.items()]
        if isinstance(d, Sequence) and not isinstance(d, (str, bytes)):
            if not all(isinstance(r, Mapping) for r in d):
                raise VizInputError("Table data as a list must hold dicts (one per row)")
            cols = _union_keys(d)
            return cols, [[r.get(c, None) for c in cols] for r in d]
        raise VizInputError(
            f"Table data must be a dict or a list of dicts, got {type(d).__name__}"
        )

    def to_html(self) -> str:
        """The table as an HTML ``<table>`` (cells escaped, numbers right-aligned)."""
        cols, rows = self.rows()
        out = ["<table>"]
        if self.caption:
            out.append(f"<caption>{html.escape(self.caption)}</caption>")
        out.append("<thead><tr>" + "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
                   + "</tr></thead><tbody>")
        for r in rows:
            cells = []
            for j, v in enumerate(r):
                text = _format_cell(v, self.float_format)
                num = isinstance(v, numbers.Number) and not isinstance(v, bool)
                tag = "th" if (j == 0 and cols and cols[0] == self.index_name
                               and isinstance(self.data, Mapping)) else "td"
                cls = ' class="num"' if num else ""
                cells.append(f"<{tag}{cls}>{html.escape(text)}</{tag}>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</tbody></table>")
        return "\n".join(out)


@dataclass
class Figure:
    """A figure embedded as PNG.

    Parameters
    ----------
    figure : matplotlib.figure.Figure or bytes
        A matplotlib figure (rendered at :data:`DPI`) or PNG bytes.
    caption : str
        Shown under the figure.
    """

    figure: object
    caption: str = ""

    def png(self) -> bytes:
        """PNG bytes of the figure (Agg canvas, :data:`DPI`, tight bounding box)."""
        fig = self.figure
        if isinstance(fig, (bytes, bytearray)):
            if not bytes(fig[:8]) == b"\x89PNG\r\n\x1a\n":
                raise VizInputError("Figure bytes are not a PNG image")
            return bytes(fig)
        if not hasattr(fig, "savefig"):
            raise VizInputError(
                f"Figure needs a matplotlib Figure or PNG bytes, got {type(fig).__name__}"
            )
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
            FigureCanvasAgg(fig)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight",
                    metadata={"Software": None})
        return buf.getvalue()

    def to_html(self) -> str:
        """An HTML ``<figure>`` with the PNG inlined as a data URL."""
        b64 = base64.b64encode(self.png()).decode("ascii")
        alt = html.escape(self.caption or "figure", quote=True)
        cap = f"<figcaption>{html.escape(self.caption)}</figcaption>" if self.caption else ""
        return f'<figure><img alt="{alt}" src="data:image/png;base64,{b64}">{cap}</figure>'


@dataclass
class Section:
    """A heading and its items (paragraph strings, tables, figures).

    Attributes
    ----------
    heading : str
        Section heading.
    items : sequence
        Paragraph strings, tables and figures, in order.
    """

    heading: str
    items: Sequence[object] = field(default_factory=list)


# --------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------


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


def time_plot(
    t,
    series: Mapping[str, object],
    *,
    ylabel: str = "",
    xlabel: str = "time [s]",
    title: str = "",
    reference: tuple | None = None,
    caption: str = "",
) -> Figure:
    """Time responses of several designs on one axes (Figs. 4.5, 4.8, 4.9).

    Parameters
    ----------
    t : array_like, shape (N,), or None
        Common time vector [s]; None when every series is a pair ``(t_i, y_i)``.
    series : dict label -> y or (t_i, y_i)
        ``y`` of shape (N,) (or (N, k): k lines labelled ``label[i]``).
    ylabel, xlabel : str
        Axis labels.
    title : str
        Axes title.
    reference : (t_r, r), optional
        A reference signal drawn dashed in black.
    caption : str
        Caption under the figure in the report.
    """
    fig, (ax,) = _new_figure()
    if reference is not None:
        tr, r = (np.asarray(x, dtype=float) for x in reference)
        ax.plot(tr, r, "k--", lw=1.0, label="reference")
    for label, ti, yi in _series(t, series, "time_plot"):
        if yi.ndim == 1:
            ax.plot(ti, yi, lw=1.3, label=label)
        else:
            for k in range(yi.shape[1]):
                ax.plot(ti, yi[:, k], lw=1.3, label=f"{label}[{k}]")
    return _finish(fig, ax, xlabel, ylabel, title, caption)


def sensitivity_plot(
    t,
    series: Mapping[str, object],
    *,
    output: str = "y",
    parameter: str = "p",
    unit: str = "",
    title: str = "",
    caption: str = "",
) -> Figure:
    """Output sensitivity to the uncertain parameter against time (Fig. 4.6).

    ``series`` as in :func:`time_plot`, values ``d output / d parameter``.

    Parameters
    ----------
    t : array_like, shape (N,), or None
        As in :func:`time_plot`.
    series : dict label -> y or (t_i, y_i)
        As in :func:`time_plot`, values ``d output / d parameter``.
    output, parameter : str
        Names used in the axis label ``d output / d parameter``.
    unit : str
        Unit of the sensitivity, appended to the label.
    title : str
        Axes title.
    caption : str
        Caption under the figure in the report.
    """
    ylabel = f"\u2202{output}/\u2202{parameter}" + (f" [{unit}]" if unit else "")
    return time_plot(t, series, ylabel=ylabel, title=title or "parametric sensitivity",
                     caption=caption)


def gamma_plot(
    p,
    gamma,
    *,
    xlabel: str = "design parameter",
    ylabel: str = "\u03b3_min",
    lower=None,
    marks: Mapping[str, tuple[float, float]] | None = None,
    title: str = "",
    caption: str = "",
) -> Figure:
    """Optimal H-infinity level against a design parameter.

    Parameters
    ----------
    p, gamma : array_like, shape (M,)
        Parameter values and gamma_min at each (NaN where infeasible: gap).
    xlabel, ylabel : str
        Axis labels.
    lower : array_like, shape (M,), optional
        A certified lower bound, drawn dotted.
    marks : dict label -> (p_i, gamma_i), optional
        Designs to mark (e.g. nominal, robust, IROD).
    title : str
        Axes title.
    caption : str
        Caption under the figure in the report.
    """
    p = np.asarray(p, dtype=float)
    g = np.asarray(gamma, dtype=float)
    if p.ndim != 1 or g.shape != p.shape:
        raise VizInputError(f"gamma_plot: p has shape {p.shape}, gamma {g.shape}; they must match")
    fig, (ax,) = _new_figure()
    ax.plot(p, g, "-o", ms=3, lw=1.3, label=ylabel)
    if lower is not None:
        lo = np.asarray(lower, dtype=float)
        if lo.shape != p.shape:
            raise VizInputError(f"gamma_plot: lower has shape {lo.shape}, expected {p.shape}")
        ax.plot(p, lo, ":", lw=1.2, label="lower bound")
    for i, (label, (pi, gi)) in enumerate((marks or {}).items()):
        ax.plot([pi], [gi], marker="D", ms=7, ls="none", color=f"C{i + 1}", label=label)
    return _finish(fig, ax, xlabel, ylabel, title, caption)


def frequency_response(sys, omega) -> np.ndarray:
    """Frequency response ``G(j w) = C (j w I - A)^{-1} B + D``.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or (A, B, C, D)
        Continuous-time LTI system.
    omega : array_like, shape (K,)
        Angular frequencies [rad/s].

    Returns
    -------
    numpy.ndarray, shape (K, p, m), complex
    """
    A, B, C, D = _abcd(sys)
    w = np.asarray(omega, dtype=float).reshape(-1)
    n = A.shape[0]
    out = np.empty((w.shape[0], D.shape[0], D.shape[1]), dtype=complex)
    eye = np.eye(n)
    for k, wk in enumerate(w):
        if n:
            out[k] = C @ np.linalg.solve(1j * wk * eye - A, B) + D
        else:
            out[k] = D
    return out


def bode_plot(
    systems: Mapping[str, object],
    *,
    omega=None,
    title: str = "",
    caption: str = "",
) -> Figure:
    """Bode diagram of several loops (magnitude [dB] and phase [deg] vs rad/s).

    SISO systems get magnitude and phase; MIMO systems their largest and
    smallest singular values (magnitude axes only).

    Parameters
    ----------
    systems : dict label -> control.StateSpace, TransferFunction or (A, B, C, D)
        The loops to draw.
    omega : array_like, optional
        Frequencies [rad/s]; default spans two decades beyond the poles.
    title : str
        Figure title.
    caption : str
        Caption under the figure in the report.
    """
    if not isinstance(systems, Mapping) or not systems:
        raise VizInputError("bode_plot: systems must be a non-empty dict label -> system")
    abcd = {str(k): _abcd(v) for k, v in systems.items()}
    w = _auto_omega(abcd.values()) if omega is None else np.asarray(omega, dtype=float)
    if w.ndim != 1 or np.any(w <= 0):
        raise VizInputError("bode_plot: omega must be a 1-D array of positive rad/s")
    any_siso = any(D.shape == (1, 1) for _, _, _, D in abcd.values())
    fig, axes = _new_figure(2 if any_siso else 1, figsize=(7.0, 5.2 if any_siso else 3.6),
                            sharex=True)
    for i, (label, m) in enumerate(abcd.items()):
        G = frequency_response(m, w)
        color = f"C{i}"
        if G.shape[1:] == (1, 1):
            g = G[:, 0, 0]
            axes[0].semilogx(w, 20 * np.log10(np.maximum(np.abs(g), 1e-300)), color=color,
                             label=label)
            axes[1].semilogx(w, np.degrees(np.unwrap(np.angle(g))), color=color, label=label)
        else:
            sv = np.linalg.svd(G, compute_uv=False)
            axes[0].semilogx(w, 20 * np.log10(np.maximum(sv[:, 0], 1e-300)), color=color,
                             label=f"{label} \u03c3_max")
            axes[0].semilogx(w, 20 * np.log10(np.maximum(sv[:, -1], 1e-300)), color=color,
                             ls="--", label=f"{label} \u03c3_min")
    axes[0].set_ylabel("magnitude [dB]")
    if any_siso:
        axes[1].set_ylabel("phase [deg]")
    axes[-1].set_xlabel("frequency [rad/s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    if title:
        axes[0].set_title(title)
    return Figure(fig, caption)


# --------------------------------------------------------------------------
# private helpers
# --------------------------------------------------------------------------


def _union_keys(maps) -> list:
    cols: list = []
    seen = set()
    for m in maps:
        for k in m:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def _format_cell(v, float_format: str) -> str:
    if v is None:
        return "\u2014"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return float_format.format(x)
    if isinstance(v, numbers.Complex):
        return float_format.format(complex(v))
    if isinstance(v, np.ndarray):
        return np.array2string(v, precision=4, separator=", ")
    return str(v)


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


def _finish(fig, ax, xlabel: str, ylabel: str, title: str, caption: str) -> Figure:
    """Labels, grid and legend of a single-axes plot, wrapped as a :class:`Figure`."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.35)
    ax.legend(loc="best", fontsize="small")
    return Figure(fig, caption)


def _new_figure(nrows: int = 1, figsize=FIGSIZE, sharex: bool = False):
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, axes


def _series(t, series: Mapping, what: str):
    if not isinstance(series, Mapping) or not series:
        raise VizInputError(f"{what}: series must be a non-empty dict label -> values")
    out = []
    for label, v in series.items():
        if isinstance(v, tuple) and len(v) == 2:
            ti, yi = np.asarray(v[0], dtype=float), np.asarray(v[1], dtype=float)
        else:
            if t is None:
                raise VizInputError(f"{what}: series {label!r} has no times; pass t or (t, y)")
            ti, yi = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
        if ti.ndim != 1 or yi.shape[:1] != ti.shape:
            raise VizInputError(
                f"{what}: series {label!r} has {yi.shape} values for {ti.shape} times"
            )
        out.append((str(label), ti, yi))
    return out


def _abcd(sys):
    if isinstance(sys, tuple) and len(sys) == 4:
        A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in sys)
    else:
        if not hasattr(sys, "A"):
            try:
                import control

                sys = control.ss(sys)
            except Exception as exc:
                raise VizInputError(
                    f"bode_plot: cannot read a state-space model from {type(sys).__name__} ({exc})"
                ) from None
        A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (sys.A, sys.B, sys.C, sys.D))
        if getattr(sys, "dt", 0) not in (0, None):
            raise VizInputError("bode_plot handles continuous-time systems only (dt = 0)")
    n = A.shape[0] if A.size else 0
    if A.size == 0:
        A = np.zeros((0, 0))
        B = np.zeros((0, D.shape[1]))
        C = np.zeros((D.shape[0], 0))
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise VizInputError(
            f"bode_plot: inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
        )
    return A, B, C, D


def _auto_omega(systems) -> np.ndarray:
    poles = []
    for A, _, _, _ in systems:
        if A.size:
            ev = np.abs(np.linalg.eigvals(A))
            poles.extend(ev[ev > 0])
    if poles:
        lo = math.floor(math.log10(min(poles))) - 2
        hi = math.ceil(math.log10(max(poles))) + 2
    else:
        lo, hi = -2, 3
    return np.logspace(lo, hi, 60 * (hi - lo) + 1)
