"""The items of a report: tables from dicts and figures embedded as PNG (see :mod:`viz.report`)."""

from __future__ import annotations

import base64
import html
import io
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from viz.errors import VizInputError

__all__ = ["Table", "Figure", "Section", "FIGSIZE", "DPI"]

#: Default figure size [in] and resolution [dots per inch].
FIGSIZE = (7.0, 3.6)
DPI = 110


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
