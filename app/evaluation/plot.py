"""A dependency-free SVG line chart of success rate against number of PCs."""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import escape

PALETTE = ("#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#ff7f0e", "#8c564b")


@dataclass(frozen=True)
class Series:
    label: str
    pcs: tuple[int, ...]
    success_rate: tuple[float, ...]  # 0..1
    # Optional 95 % interval per point (0..1), drawn as error bars.
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None


def line_chart_svg(title: str, series: tuple[Series, ...], max_pcs: int) -> str:
    # The legend sits right of the plot; ~7 px per character of 12 px sans-serif.
    legend_width = 50 + 7 * max((len(line.label) for line in series), default=0)
    left, right, top, bottom = 60, legend_width, 40, 50
    width, height = 380 + right, 360
    plot_w, plot_h = width - left - right, height - top - bottom

    def x(pc: float) -> float:
        return left + (pc - 1) / max(max_pcs - 1, 1) * plot_w

    def y(rate: float) -> float:
        return top + (1.0 - rate) * plot_h

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'font-family="sans-serif" font-size="12">',
        '<rect width="100%" height="100%" fill="white"/>',
        f'<text x="{width / 2:.0f}" y="22" text-anchor="middle" font-size="14">{escape(title)}</text>',
    ]
    for tick in range(0, 101, 20):
        ty = y(tick / 100)
        parts.append(
            f'<line x1="{left}" x2="{left + plot_w}" y1="{ty:.1f}" y2="{ty:.1f}" stroke="#ddd"/>'
        )
        parts.append(f'<text x="{left - 6}" y="{ty + 4:.1f}" text-anchor="end">{tick}</text>')
    for pc in range(1, max_pcs + 1):
        tx = x(pc)
        parts.append(f'<text x="{tx:.1f}" y="{top + plot_h + 18}" text-anchor="middle">{pc}</text>')
    parts.append(
        f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#444"/>'
    )
    parts.append(
        f'<text x="{left + plot_w / 2:.0f}" y="{height - 12}" text-anchor="middle">number of PCs</text>'
    )
    parts.append(
        f'<text transform="translate(16 {top + plot_h / 2:.0f}) rotate(-90)" '
        'text-anchor="middle">success rate [%]</text>'
    )
    for index, line in enumerate(series):
        colour = PALETTE[index % len(PALETTE)]
        points = " ".join(
            f"{x(pc):.1f},{y(rate):.1f}"
            for pc, rate in zip(line.pcs, line.success_rate, strict=True)
        )
        parts.append(
            f'<polyline points="{points}" fill="none" stroke="{colour}" stroke-width="2"/>'
        )
        if line.low is not None and line.high is not None:
            for pc, low, high in zip(line.pcs, line.low, line.high, strict=True):
                # Nudged sideways per line so overlapping bars stay readable.
                bx = x(pc) + (index - (len(series) - 1) / 2) * 3
                parts.append(
                    f'<path d="M{bx - 3:.1f},{y(low):.1f}H{bx + 3:.1f}M{bx:.1f},{y(low):.1f}'
                    f'V{y(high):.1f}M{bx - 3:.1f},{y(high):.1f}H{bx + 3:.1f}" '
                    f'stroke="{colour}" stroke-width="1.2" fill="none"/>'
                )
        for pc, rate in zip(line.pcs, line.success_rate, strict=True):
            parts.append(f'<circle cx="{x(pc):.1f}" cy="{y(rate):.1f}" r="3.5" fill="{colour}"/>')
        ly = top + 14 + index * 18
        parts.append(
            f'<line x1="{left + plot_w + 12}" x2="{left + plot_w + 30}" y1="{ly - 4}" '
            f'y2="{ly - 4}" stroke="{colour}" stroke-width="2"/>'
        )
        parts.append(f'<text x="{left + plot_w + 36}" y="{ly}">{escape(line.label)}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


CAUSE_COLOURS = {
    "ok": "#2ca02c",
    "not_grasped": "#7f7f7f",
    "dropped": "#d62728",
    "slipped": "#ff7f0e",
    "not_actuated": "#1f77b4",
    "not_held": "#9467bd",
}


@dataclass(frozen=True)
class CauseSeries:
    label: str
    pcs: tuple[int, ...]
    causes: tuple[dict[str, int], ...]  # per k: trials per cause


def cause_chart_svg(title: str, series: tuple[CauseSeries, ...], max_pcs: int) -> str:
    """One panel per synergy line: a stacked bar of trial causes for each number of PCs."""
    panel_h, bar_w, left, top = 70, 22, 230, 40
    width = left + max_pcs * (bar_w + 8) + 20
    height = top + len(series) * (panel_h + 14) + 50
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'font-family="sans-serif" font-size="12">',
        '<rect width="100%" height="100%" fill="white"/>',
        f'<text x="{width / 2:.0f}" y="22" text-anchor="middle" font-size="14">{escape(title)}</text>',
    ]
    for row, line in enumerate(series):
        y0 = top + row * (panel_h + 14)
        parts.append(f'<text x="{left - 8}" y="{y0 + panel_h / 2 + 4:.0f}" text-anchor="end">'
                     f"{escape(line.label)}</text>")  # fmt: skip
        parts.append(f'<line x1="{left - 4}" x2="{width - 16}" y1="{y0 + panel_h}" '
                     f'y2="{y0 + panel_h}" stroke="#444"/>')  # fmt: skip
        for pc, counts in zip(line.pcs, line.causes, strict=True):
            total = max(sum(counts.values()), 1)
            x0 = left + (pc - 1) * (bar_w + 8)
            y = float(y0 + panel_h)
            for cause, colour in CAUSE_COLOURS.items():
                h = panel_h * counts.get(cause, 0) / total
                if h > 0:
                    y -= h
                    parts.append(f'<rect x="{x0}" y="{y:.1f}" width="{bar_w}" height="{h:.1f}" '
                                 f'fill="{colour}"><title>{pc} PC: {cause} '
                                 f"{counts[cause]}</title></rect>")  # fmt: skip
    axis_y = top + len(series) * (panel_h + 14)
    for pc in range(1, max_pcs + 1):
        x = left + (pc - 1) * (bar_w + 8) + bar_w / 2
        parts.append(f'<text x="{x:.0f}" y="{axis_y + 2}" text-anchor="middle">{pc}</text>')
    parts.append(f'<text x="{left + max_pcs * (bar_w + 8) / 2:.0f}" y="{axis_y + 16}" '
                 'text-anchor="middle">number of PCs</text>')  # fmt: skip
    lx = 10
    for cause, colour in CAUSE_COLOURS.items():
        parts.append(f'<rect x="{lx}" y="{height - 18}" width="12" height="12" fill="{colour}"/>')
        parts.append(f'<text x="{lx + 16}" y="{height - 8}">{cause}</text>')
        lx += 24 + 7 * len(cause)
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
