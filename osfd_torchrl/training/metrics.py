"""The run's machine-readable record: ``metrics.csv`` (one row per log interval) and the learning curve."""

from __future__ import annotations

import csv
import math
from pathlib import Path

COLUMNS = ["frames", "updates", "episodes", "wall_time", "return_mean", "return_last", "success_rate",
           "episode_length", "loss", "epsilon", "entropy", "clip_fraction"]


class MetricsCSV:
    """Append rows to ``metrics.csv``; the header is fixed by the first row (kept when resuming)."""

    def __init__(self, path: Path, extra_columns: list[str]) -> None:
        self.path = Path(path)
        if self.path.exists() and self.path.stat().st_size:
            with self.path.open() as f:
                self.columns = next(csv.reader(f))
        else:
            self.columns = COLUMNS + [c for c in extra_columns if c not in COLUMNS]
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(self.columns)

    def write(self, row: dict[str, float]) -> None:
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow(["" if row.get(c) is None else _fmt(row[c]) for c in self.columns])

    def truncate_after(self, frames: int) -> None:
        """Drop rows logged after ``frames`` (a crash after the last checkpoint left them behind)."""
        rows = read_metrics(self.path)
        with self.path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for r in rows:
                if float(r["frames"]) <= frames:
                    w.writerow([r.get(c, "") for c in self.columns])


def _fmt(v) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def read_metrics(path: Path) -> list[dict[str, str]]:
    with Path(path).open() as f:
        return list(csv.DictReader(f))


def plot_learning_curve(csv_path: Path, png_path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(csv_path)
    pts = [(float(r["frames"]), float(r["return_mean"])) for r in rows if r.get("return_mean")]
    succ = [(float(r["frames"]), float(r["success_rate"])) for r in rows if r.get("success_rate")]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if pts:
        ax.plot(*zip(*pts), label="episode return")
    ax.set_xlabel("frames")
    ax.set_ylabel("return")
    if succ:
        ax2 = ax.twinx()
        ax2.plot(*zip(*succ), color="tab:green", alpha=0.6, label="success rate")
        ax2.set_ylabel("success rate")
        ax2.set_ylim(-0.05, 1.05)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
