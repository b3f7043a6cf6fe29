"""Shared look of eeso figures: controller colours and rc settings."""

from __future__ import annotations

from typing import Any

CONTROLLER_COLORS: dict[str, str] = {
    "eeso": "#1b9e77",
    "eso": "#d95f02",
    "eso-ff": "#7570b3",
    "ideal": "#666666",
}
REFERENCE_COLOR = "#000000"


def controller_color(name: str) -> str:
    """The colour of controller ``name`` in every eeso figure."""
    return CONTROLLER_COLORS.get(name, "#e7298a")


def use_style() -> dict[str, Any]:
    """Apply and return eeso's matplotlib rc settings (readable at README width)."""
    import matplotlib

    rc: dict[str, Any] = {
        "figure.dpi": 110,
        "savefig.dpi": 150,
        "savefig.bbox": "tight",
        "font.size": 10,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "legend.frameon": False,
        "lines.linewidth": 1.6,
    }
    matplotlib.rcParams.update(rc)  # type: ignore[arg-type]
    return rc
