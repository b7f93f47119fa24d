"""The figures' common look (a paper-ready style) and how they are written.

Figures are built on matplotlib's object API with the Agg canvas (no display, no
change of the global backend) and a fixed layout: margins are given, not searched
for (matplotlib's constrained layout took most of the figures' time).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from sparedof.errors import ConfigurationError

__all__ = ["FORMATS", "RC", "context", "figure", "log_axis", "parse_formats", "save", "title"]

FORMATS = ("png", "pdf", "svg")
"""File formats a figure can be written in."""

PNG_DPI = 200
"""Resolution of PNG files, dots per inch (a figure 7 in wide: 1400 px)."""

RC: dict[str, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.3,
    "legend.frameon": False,
    "pdf.fonttype": 42,  # TrueType in PDF: editable text, accepted by publishers
    "svg.fonttype": "none",  # text stays text in SVG
}
"""matplotlib settings of every sparedof figure (applied while it is built and saved)."""


def context() -> Any:
    """A ``with`` block in which artists take sparedof's style (:data:`RC`)."""
    import matplotlib

    settings: Any = RC  # matplotlib's stubs want literal keys
    return matplotlib.rc_context(settings)


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _power_of_ten(value: float, _pos: Any = None) -> str:
    import math

    if value <= 0 or not math.isfinite(value):
        return ""
    exponent = round(math.log10(value))
    return "10" + str(exponent).translate(_SUPERSCRIPT)


def log_axis(ax: Any) -> None:
    """A log-scale y axis labelled 10⁻² … in plain text, decades only (no mathtext: cheap)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10.0, numticks=7))
    ax.yaxis.set_major_formatter(FuncFormatter(_power_of_ten))
    ax.yaxis.set_minor_locator(NullLocator())


def title(ax: Any, text: str) -> None:
    """An axes title at a fixed height (matplotlib's automatic placement is slow)."""
    ax.set_title(text, y=1.0, pad=4.0)


def parse_formats(spec: str | Iterable[str]) -> tuple[str, ...]:
    """``"png,pdf"`` (or a list) as a tuple of formats, each once, in the given order.

    Raises:
        ConfigurationError: an empty list or a format not in :data:`FORMATS`.
    """
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    out = tuple(dict.fromkeys(s.strip().lower().lstrip(".") for s in items if s.strip()))
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise ConfigurationError(
            f"figure format {', '.join(bad) or repr(spec)} is not one of {', '.join(FORMATS)} "
            "(give e.g. --format png,pdf)"
        )
    return out


def figure(
    rows: int = 1,
    cols: int = 1,
    size: tuple[float, float] = (7.0, 3.2),
    margins: tuple[float, float, float, float] = (0.09, 0.98, 0.15, 0.97),
    space: tuple[float, float] = (0.25, 0.35),
    **subplots: Any,
) -> tuple[Any, Any]:
    """A figure and its (rows, cols) axes with a fixed layout.

    Args:
        size: width, height, inches.
        margins: left, right, bottom, top, as fractions of the figure.
        space: horizontal and vertical space between axes, fractions of an axis.
        **subplots: passed to ``Figure.subplots`` (``sharex``, ``sharey``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with context():
        fig = Figure(figsize=size)
        FigureCanvasAgg(fig)
        axes = fig.subplots(rows, cols, squeeze=False, **subplots)
    left, right, bottom, top = margins
    fig.subplots_adjust(
        left=left, right=right, bottom=bottom, top=top, wspace=space[0], hspace=space[1]
    )
    return fig, axes


def save(fig: Any, path: Path | str, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write ``fig`` once per format, next to ``path`` (its suffix replaced), atomically.

    Returns:
        the files written.

    Raises:
        OutputError: a file cannot be written (:mod:`sparedof.atomic`).
    """
    from sparedof.atomic import atomic_open

    base = Path(path)
    base.parent.mkdir(parents=True, exist_ok=True)
    out = []
    with context():
        for fmt in parse_formats(formats):
            target = base.with_suffix("." + fmt)
            with atomic_open(target, "wb") as fh:  # the one atomic writer
                if fmt == "png":  # light compression: a third of the time, files ~1.3x larger
                    fig.savefig(fh, format=fmt, dpi=PNG_DPI, pil_kwargs={"compress_level": 2})
                else:
                    fig.savefig(fh, format=fmt)
            out.append(target)
    return out
