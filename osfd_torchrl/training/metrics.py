"""The run's machine-readable record: ``metrics.csv`` (one row per log interval) and the learning curve."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError
from ..extras import require_extra
from .run_dir import replace_atomically, write_text

COLUMNS = ["frames", "updates", "episodes", "wall_time", "return_mean", "return_last", "success_rate",
           "episode_length", "loss", "epsilon", "entropy", "clip_fraction"]
# eval_curve.csv (eval.interval > 0): the greedy policy's evaluation during training; wall_time is the
# training's own (evaluation time excluded), so a curve's frames and seconds to a threshold read off it
CURVE_COLUMNS = ["frames", "wall_time", "episodes", "mean", "std", "success_rate"]


class MetricsCSV:
    """Append rows to ``metrics.csv`` (or, with ``columns=CURVE_COLUMNS``, ``eval_curve.csv``); the header
    is fixed by the first row (kept when resuming)."""

    def __init__(self, path: Path, extra_columns: list[str], columns: list[str] = COLUMNS) -> None:
        self.path = Path(path)
        if self.path.exists() and self.path.stat().st_size:
            self.columns = read_table(self.path).header
            if "frames" not in self.columns:
                raise ConfigError(f"resume: {self.path} has no metrics header (its first line: {self.columns})")
        else:
            self.columns = columns + [c for c in extra_columns if c not in columns]
            write_text(self.path, _line(self.columns))

    def write(self, row: dict[str, float]) -> None:
        line = _line(["" if row.get(c) is None else _fmt(row[c]) for c in self.columns])
        with self.path.open("a", newline="") as f:
            f.write(line)  # one write per row: a kill tears at most the last line, which readers drop

    def truncate_after(self, frames: int) -> list[str]:
        """Keep the good rows up to ``frames`` (the checkpoint's count: a crash after it left later rows
        behind), in a new file renamed over the old one. Returns the bad lines dropped, named."""
        table = read_table(self.path)
        keep = [row for _, row in table.rows if float(row["frames"]) <= frames]
        write_text(self.path, _line(table.header) + "".join(_line([row[c] for c in table.header]) for row in keep))
        return [f"{self.path}: line {n}: {why}" for n, why in table.problems]


def _line(cells: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow(cells)
    return buf.getvalue()


def _fmt(v) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def _numeric(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


@dataclass
class Table:
    header: list[str]
    rows: list[tuple[int, dict[str, str]]] = field(default_factory=list)  # (line number, cells by column)
    problems: list[tuple[int, str]] = field(default_factory=list)  # (line number, why it was dropped)


def read_table(path: Path) -> Table:
    """A metrics file read defensively: a line with the wrong number of fields, a non-numeric cell, no
    ``frames`` value, or an unfinished last line (no newline: a write torn by a kill) is dropped and
    named in ``problems``; every other line is kept, the ones after a bad line included."""
    text = Path(path).read_text(errors="replace")
    lines = text.splitlines(keepends=True)
    if not lines:
        return Table([])
    header = next(csv.reader([lines[0]]))
    table = Table(header)
    if not lines[0].endswith("\n"):
        table.problems.append((1, "unfinished header line (no newline)"))
        return table
    for n, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        if not raw.endswith("\n"):
            table.problems.append((n, "unfinished last line (no newline: a write cut short)"))
            break
        try:
            cells = next(csv.reader([raw]))
        except csv.Error as err:
            table.problems.append((n, str(err)))
            continue
        if len(cells) != len(header):
            table.problems.append((n, f"{len(cells)} fields, the header has {len(header)}"))
            continue
        bad = [f"{c}={v!r}" for c, v in zip(header, cells) if v != "" and not _numeric(v)]
        if bad:
            table.problems.append((n, f"not a number: {', '.join(bad)}"))
            continue
        row = dict(zip(header, cells))
        if row.get("frames", "") == "":
            table.problems.append((n, "no frames value"))
            continue
        table.rows.append((n, row))
    return table


def read_metrics(path: Path) -> list[dict[str, str]]:
    """The good rows of a metrics file (see ``read_table``)."""
    return [row for _, row in read_table(path).rows]


def truncate_logger_files(logs_dir: Path, frames: int) -> list[str]:
    """The CSV logger's ``<exp>/scalars/<name>.csv`` files (``step,value`` lines, appended to on resume)
    cut back to ``step <= frames`` the way ``metrics.csv`` is; returns the bad lines dropped, named."""
    problems = []
    for path in sorted(Path(logs_dir).glob("*/scalars/*.csv")):
        keep = []
        for n, raw in enumerate(path.read_text(errors="replace").splitlines(keepends=True), start=1):
            cells = raw.rstrip("\n").split(",")
            if not raw.endswith("\n") or len(cells) != 2 or not all(_numeric(c) for c in cells):
                problems.append(f"{path}: line {n}: not a 'step,value' line: {raw.rstrip()!r}")
            elif float(cells[0]) <= frames:
                keep.append(raw)
        write_text(path, "".join(keep))
    return problems


def plot_learning_curve(csv_path: Path, png_path: Path, title: str) -> None:
    """``learning_curve.png`` from ``metrics.csv``; ``MissingExtra`` without matplotlib (the report extra)."""
    require_extra("report", "learning_curve.png", only=("matplotlib",))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(csv_path)
    pts = [(float(r["frames"]), float(r["return_mean"])) for r in rows if r.get("return_mean")]
    succ = [(float(r["frames"]), float(r["success_rate"])) for r in rows if r.get("success_rate")]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    lines = []
    if pts:
        lines += ax.plot(*zip(*pts), color="tab:blue", marker="o" if len(pts) < 4 else None,
                         label="episode return (mean over the log window; left axis)")
    ax.set_xlabel("frames")
    ax.set_ylabel("episode return", color="tab:blue")
    if succ:  # a second scale, so every line says in the legend which axis it reads against
        ax2 = ax.twinx()
        lines += ax2.plot(*zip(*succ), color="tab:green", alpha=0.7, marker="o" if len(succ) < 4 else None,
                          label="success rate (right axis)")
        ax2.set_ylabel("success rate", color="tab:green")
        ax2.set_ylim(-0.05, 1.05)
    if lines:
        ax.legend(lines, [ln.get_label() for ln in lines], fontsize=7, loc="best")
    ax.set_title(title)
    fig.tight_layout()
    replace_atomically(Path(png_path), lambda f: fig.savefig(f, format="png", dpi=100))
    plt.close(fig)
