"""The benchmark report: ``report.md`` with tables and embedded PNG plots, every table as CSV and JSON.

Layout under a suite's output folder::

    report.md             tables, plots and a short reading of each table, computed from its numbers
    report.html           the same as one self-contained page (figures and video inline, the manifest)
    tables/<name>.csv     every table, also as tables/<name>.json ({"title", "columns", "rows"})
    figures/<name>.png    every plot (matplotlib, Agg backend)
    raw/<part>.json       per-trajectory / per-episode results the tables aggregate
    manifest.json         versions, parameters, seeds, data, executor, timings, failures
    cells/<id>.json       the cell cache (what a re-run skips)
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pace_twin.files import atomic_path, atomic_write_text

__all__ = ["Table", "Report", "fmt", "report_html"]

def fmt(value: Any, spec: str = ".4g") -> str:
    """A table cell as text: floats with ``spec`` (NaN shown as "-"), everything else with ``str``."""
    if isinstance(value, float):
        return "-" if math.isnan(value) else format(value, spec)
    return str(value)


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass
class Table:
    """A result table: ``rows`` of values under ``columns``; ``reading`` is its one-paragraph summary,
    repeated at the top of the report ("In one minute") when ``headline``."""

    name: str
    title: str
    columns: list[str]
    rows: list[list[Any]]
    reading: str = ""
    floatfmt: str = ".4g"
    headline: bool = True

    def to_markdown(self) -> str:
        head = "| " + " | ".join(self.columns) + " |\n|" + "---|" * len(self.columns) + "\n"
        body = "".join("| " + " | ".join(fmt(v, self.floatfmt) for v in row) + " |\n" for row in self.rows)
        return head + body

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow(["" if isinstance(v, float) and math.isnan(v) else repr(v) if isinstance(v, float)
                             else v for v in row])
        return buf.getvalue()

    def to_json(self) -> dict:
        return {"title": self.title, "columns": self.columns,
                "rows": [[_json_value(v) for v in row] for row in self.rows]}


@dataclass
class Report:
    """Collects sections of tables, figures and text, writing each table and figure as it is added."""

    out: Path
    title: str
    intro: str = ""
    blocks: list[str] = field(default_factory=list)
    readings: list[tuple[str, str]] = field(default_factory=list)

    def __post_init__(self):
        self.out = Path(self.out)

    def section(self, heading: str, text: str = "") -> None:
        self.blocks.append(f"## {heading}\n\n" + (text.strip() + "\n\n" if text else ""))

    def text(self, text: str) -> None:
        self.blocks.append(text.strip() + "\n\n")

    def table(self, table: Table) -> None:
        """Append ``table`` to the report and write ``tables/<name>.csv`` and ``.json``."""
        atomic_write_text(self.out / "tables" / f"{table.name}.csv", table.to_csv())
        atomic_write_text(self.out / "tables" / f"{table.name}.json",
                          json.dumps(table.to_json(), indent=1, allow_nan=False))
        block = f"**{table.title}** ([csv](tables/{table.name}.csv), [json](tables/{table.name}.json))\n\n"
        block += table.to_markdown() + "\n"
        if table.reading:
            block += f"*Reading:* {table.reading.strip()}\n\n"
            if table.headline:
                self.readings.append((table.title, table.reading.strip()))
        self.blocks.append(block)

    def figure(self, name: str, fig, caption: str) -> Path:
        """Save the matplotlib ``fig`` as ``figures/<name>.png`` (then close it) and embed it."""
        import matplotlib.pyplot as plt

        path = self.out / "figures" / f"{name}.png"
        try:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=100, bbox_inches="tight")
        finally:
            plt.close(fig)
        self.blocks.append(f"![{caption}](figures/{name}.png)\n\n*{caption}*\n\n")
        return path

    def raw(self, name: str, records: Any) -> Path:
        """Write the per-episode/per-trajectory ``records`` a table aggregates as ``raw/<name>.json``."""
        path = self.out / "raw" / f"{name}.json"
        atomic_write_text(path, json.dumps(records, indent=1, sort_keys=True, allow_nan=False))
        return path

    def markdown(self) -> str:
        """The report as Markdown: title, intro, "In one minute" (every table's reading), the sections."""
        text = f"# {self.title}\n\n" + (self.intro.strip() + "\n\n" if self.intro else "")
        if self.readings:
            text += "## In one minute\n\n" + "".join(f"- **{t}**: {r}\n" for t, r in self.readings) + "\n"
        return text + "".join(self.blocks)

    def write(self) -> Path:
        """Write ``report.md`` (see :meth:`markdown`)."""
        text = self.markdown()
        path = self.out / "report.md"
        atomic_write_text(path, text)
        return path

    def write_html(self, manifest: dict | None = None, media_root: Path | None = None) -> Path:
        """Write ``report.html`` beside report.md: :func:`report_html` of :meth:`markdown`. Linked files are
        looked up in the report's folder, then in ``media_root`` (the final folder, when the report is
        written to a staging folder that does not hold the cells' artifacts, such as the video)."""
        path = self.out / "report.html"
        roots = (self.out,) if media_root is None else (self.out, Path(media_root))
        atomic_write_text(path, report_html(self.markdown(), roots, self.title, manifest))
        return path


_MEDIA = {".png": "image/png", ".jpg": "image/jpeg", ".svg": "image/svg+xml", ".mp4": "video/mp4",
          ".webm": "video/webm"}
_STYLE = """body{font:14px/1.45 system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1em;font-size:13px}th,td{border:1px solid #ccc;padding:2px 6px}
th{background:#f3f3f3}td{text-align:right}td:first-child{text-align:left}img,video{max-width:100%}
pre{background:#f7f7f7;padding:.6em;overflow:auto;font-size:12px}code{background:#f3f3f3}"""


def _data_uri(path: Path) -> str:
    import base64

    return f"data:{_MEDIA[path.suffix.lower()]};base64,{base64.b64encode(path.read_bytes()).decode()}"


def report_html(markdown_text: str, folder: Path | tuple[Path, ...], title: str,
                manifest: dict | None = None) -> str:
    """``markdown_text`` (a report.md whose links are relative to ``folder``, or to the first of several
    folders that holds the linked file) as one self-contained HTML
    page: every image inline as a data URI, every linked video as an inline ``<video>`` that plays on
    opening, tables as HTML tables, and the ``manifest`` at the end. Links to other files (CSV, JSON)
    stay relative: they work where the page lies beside its folder."""
    import html
    import re

    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    roots = (folder,) if isinstance(folder, Path) else tuple(folder)

    def locate(rel: str) -> Path:
        candidates = [Path(root) / rel for root in roots]
        return next((c for c in candidates if c.is_file()), candidates[0])

    def image(m: re.Match) -> str:
        path = locate(html.unescape(m.group(2)))
        return m.group(1) + (_data_uri(path) if path.suffix.lower() in _MEDIA and path.is_file() else m.group(2)) \
            + m.group(3)

    def video(m: re.Match) -> str:
        path = locate(html.unescape(m.group(1)))
        if not path.is_file():
            return m.group(0)
        return (f'<video controls muted autoplay loop playsinline preload="auto" src="{_data_uri(path)}" '
                f'onerror="this.insertAdjacentText(\'afterend\', \' (this browser cannot decode the video; open '
                f'{html.escape(m.group(1))})\')"></video><br>{m.group(0)}')

    body = re.sub(r'(<img [^>]*src=")([^"]+)(")', image, body)
    body = re.sub(r'<a href="([^"]+\.(?:mp4|webm))">[^<]*</a>', video, body)
    if manifest is not None:
        import json

        body += ("<h2>Manifest</h2><details><summary>versions, parameters, seeds, data, input files, timings"
                 "</summary><pre>" + html.escape(json.dumps(manifest, indent=1, sort_keys=True, default=str))
                 + "</pre></details>")
    return (f'<!doctype html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{_STYLE}</style></head>\n<body>\n{body}\n</body></html>\n")


def matplotlib_agg():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
