"""Method colours: every registered method distinct from every other, by CIEDE2000.

The colour difference is computed here from the textbook formulas (sRGB to CIE XYZ to
CIELAB under D65, then CIEDE2000 as given by Sharma, Wu and Dalal, Color Res. Appl. 30,
2005), checked first against pairs of that paper's published test data.
"""

from __future__ import annotations

import itertools
import math

import pytest

from eeso.controllers import CONTROLLERS
from eeso.plotting.style import OTHER_METHOD_COLOR, REFERENCE_COLOR, controller_color

#: smallest CIEDE2000 difference between two methods' colours: 10 and more reads as two
#: different colours at a glance (2 to 3 is a just-noticeable difference)
MIN_DELTA_E = 15.0


def srgb_to_lab(hex_color: str) -> tuple[float, float, float]:
    """CIELAB (D65 white) of an sRGB colour ``#rrggbb``."""
    rgb = [int(hex_color[i : i + 2], 16) / 255.0 for i in (1, 3, 5)]
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    m = (
        (0.4124564, 0.3575761, 0.1804375),
        (0.2126729, 0.7151522, 0.0721750),
        (0.0193339, 0.1191920, 0.9503041),
    )
    xyz = [sum(a * c for a, c in zip(row, lin, strict=True)) for row in m]
    white = (0.95047, 1.0, 1.08883)

    def f(t: float) -> float:
        d = 6.0 / 29.0
        return t ** (1.0 / 3.0) if t > d**3 else t / (3 * d * d) + 4.0 / 29.0

    fx, fy, fz = (f(v / w) for v, w in zip(xyz, white, strict=True))
    return 116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)


def delta_e00(lab1: tuple[float, float, float], lab2: tuple[float, float, float]) -> float:
    """CIEDE2000 colour difference (kL = kC = kH = 1)."""
    (l1, a1, b1), (l2, a2, b2) = lab1, lab2
    c_bar = 0.5 * (math.hypot(a1, b1) + math.hypot(a2, b2))
    g = 0.5 * (1.0 - math.sqrt(c_bar**7 / (c_bar**7 + 25.0**7)))
    a1p, a2p = (1.0 + g) * a1, (1.0 + g) * a2
    c1p, c2p = math.hypot(a1p, b1), math.hypot(a2p, b2)
    h1p = math.degrees(math.atan2(b1, a1p)) % 360.0 if c1p else 0.0
    h2p = math.degrees(math.atan2(b2, a2p)) % 360.0 if c2p else 0.0
    dh = 0.0
    if c1p * c2p:
        dh = h2p - h1p
        dh = dh - 360.0 if dh > 180.0 else dh + 360.0 if dh < -180.0 else dh
    d_l, d_c = l2 - l1, c2p - c1p
    d_h = 2.0 * math.sqrt(c1p * c2p) * math.sin(math.radians(dh / 2.0))
    l_bar, cp_bar = 0.5 * (l1 + l2), 0.5 * (c1p + c2p)
    if c1p * c2p == 0:
        h_bar = h1p + h2p
    elif abs(h1p - h2p) <= 180.0:
        h_bar = 0.5 * (h1p + h2p)
    else:
        h_bar = 0.5 * (h1p + h2p + (360.0 if h1p + h2p < 360.0 else -360.0))
    t = (
        1.0
        - 0.17 * math.cos(math.radians(h_bar - 30.0))
        + 0.24 * math.cos(math.radians(2.0 * h_bar))
        + 0.32 * math.cos(math.radians(3.0 * h_bar + 6.0))
        - 0.20 * math.cos(math.radians(4.0 * h_bar - 63.0))
    )
    d_theta = 30.0 * math.exp(-(((h_bar - 275.0) / 25.0) ** 2))
    r_c = 2.0 * math.sqrt(cp_bar**7 / (cp_bar**7 + 25.0**7))
    s_l = 1.0 + 0.015 * (l_bar - 50.0) ** 2 / math.sqrt(20.0 + (l_bar - 50.0) ** 2)
    s_c = 1.0 + 0.045 * cp_bar
    s_h = 1.0 + 0.015 * cp_bar * t
    r_t = -math.sin(math.radians(2.0 * d_theta)) * r_c
    return math.sqrt(
        (d_l / s_l) ** 2 + (d_c / s_c) ** 2 + (d_h / s_h) ** 2 + r_t * (d_c / s_c) * (d_h / s_h)
    )


@pytest.mark.parametrize(
    ("lab1", "lab2", "expected"),
    [  # pairs 1, 7, 17 and 25 of Sharma et al.'s table 1
        ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
        ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
        ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
        ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
    ],
)
def test_delta_e00_matches_the_published_test_data(lab1, lab2, expected) -> None:  # type: ignore[no-untyped-def]
    assert delta_e00(lab1, lab2) == pytest.approx(expected, abs=1e-4)
    assert delta_e00(lab2, lab1) == pytest.approx(expected, abs=1e-4)


def test_srgb_to_lab_known_points() -> None:
    assert srgb_to_lab("#ffffff") == pytest.approx((100.0, 0.0, 0.0), abs=0.01)
    assert srgb_to_lab("#000000") == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert srgb_to_lab("#ff0000") == pytest.approx((53.24, 80.09, 67.20), abs=0.05)


def _closest(colors: dict[str, str]) -> tuple[float, str, str]:
    labs = {name: srgb_to_lab(c) for name, c in colors.items()}
    return min((delta_e00(labs[a], labs[b]), a, b) for a, b in itertools.combinations(labs, 2))


def test_every_registered_method_has_its_own_colour() -> None:
    """eeso and nleso were two greens 1.2 apart; now every pair is at least 15 apart."""
    colors = {name: controller_color(name) for name in CONTROLLERS}
    colors["a method registered later"] = OTHER_METHOD_COLOR
    colors["the reference"] = REFERENCE_COLOR
    assert len(CONTROLLERS) >= 9
    d, a, b = _closest(colors)
    assert d >= MIN_DELTA_E, f"{a} {colors[a]} and {b} {colors[b]}: delta E00 {d:.1f}"


def test_the_bench_figures_use_those_colours() -> None:
    from eeso.bench.figures import method_colors

    colors = method_colors(list(CONTROLLERS))
    assert colors == {name: controller_color(name) for name in CONTROLLERS}
    d, a, b = _closest(colors)
    assert d >= MIN_DELTA_E, f"{a} and {b}: delta E00 {d:.1f}"
