"""The benchmark report: ``report.md`` with tables and embedded PNG plots, every table as CSV and JSON.

Layout under a suite's output folder::

    report.md             tables, plots and a short reading of each table, computed from its numbers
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
import platform
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from pace_twin.files import atomic_path, atomic_write_text

__all__ = ["Table", "Report", "library_versions", "fmt"]

#: Libraries whose versions every manifest records.
KEY_LIBRARIES = ("pace-twin", "numpy", "numba", "scipy", "torch", "mujoco", "mink", "ruckig", "gymnasium",
                 "stable-baselines3", "optuna", "ray", "matplotlib", "opencv-python-headless")


def library_versions() -> dict[str, str | None]:
    """Versions of Python, the platform and :data:`KEY_LIBRARIES` (None where not installed)."""
    out: dict[str, str | None] = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in KEY_LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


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

    def write(self) -> Path:
        """Write ``report.md`` (title, intro, "In one minute": every table's reading, then the sections)."""
        text = f"# {self.title}\n\n" + (self.intro.strip() + "\n\n" if self.intro else "")
        if self.readings:
            text += "## In one minute\n\n" + "".join(f"- **{t}**: {r}\n" for t, r in self.readings) + "\n"
        text += "".join(self.blocks)
        path = self.out / "report.md"
        atomic_write_text(path, text)
        return path


def matplotlib_agg():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
