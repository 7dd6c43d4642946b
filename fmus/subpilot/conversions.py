"""Units of the study (ft, slug, s, lb; rad inside, deg at the edges).

The thesis uses a 6080 ft nautical mile: its DSL listings give UC = 15.2, 18.58 and
25.33 ft/s for 9, 11 and 15 kn (coefficients.md, units).
"""
import math

FT_PER_S_PER_KN = 6080.0 / 3600.0  #: 1 kn = 1.68889 ft/s
DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
RHO_SLUG_FT3 = 1.9905  #: sea-water density, slug/ft^3 (coefficients.md, sections 1-3)
LB_PER_SLUG_FT_S2 = 1.0  #: 1 lb = 1 slug ft/s^2
G_FT_S2 = 32.174  #: standard gravity, ft/s^2


def kn_to_fps(speed_kn: float) -> float:
    """Knots to ft/s (6080 ft nautical mile)."""
    return speed_kn * FT_PER_S_PER_KN


def fps_to_kn(speed_fps: float) -> float:
    """ft/s to knots (6080 ft nautical mile)."""
    return speed_fps / FT_PER_S_PER_KN
