"""Review colours: raw motion in pink, refined in teal, one shade per character (linear RGB in 0..1)."""

from __future__ import annotations

RAW_COLORS = ((1.00, 0.41, 0.71), (0.85, 0.25, 0.55), (1.00, 0.62, 0.80), (0.70, 0.15, 0.45))
REFINED_COLORS = ((0.00, 0.60, 0.60), (0.10, 0.75, 0.65), (0.00, 0.45, 0.50), (0.35, 0.80, 0.80))
CLIP_COLORS = ((0.25, 0.45, 0.85), (0.90, 0.60, 0.15), (0.45, 0.70, 0.30), (0.60, 0.40, 0.75))
ROLES = {"raw": RAW_COLORS, "refined": REFINED_COLORS, "clip": CLIP_COLORS}


def role_color(role: str, index: int) -> tuple[float, float, float]:
    """The colour of character `index` of a "raw", "refined" or plain "clip" motion (shades repeat after four)."""
    palette = ROLES[role]
    return palette[index % len(palette)]


def hex_color(rgb: tuple[float, float, float]) -> str:
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgb)
