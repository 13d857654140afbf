"""Before/after plots of two ArtifactReports (raw pink, refined teal), matplotlib's Agg backend, PNG files.

- root_height.png: pelvis height (solid) and lowest collision point (dashed) over time, per character.
- penetration.png: self-penetration rho_t per character (and inter-character rho_t with several), peaks marked.
- feet.png: per foot, its lowest point's height and its horizontal speed; stance (contact) frames shaded, raw in
  the lower half of each panel, refined in the upper half.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.plots import find_peaks
from ..atomic import atomic_path
from .colors import role_color

COMPARE_PLOTS = ("root_height.png", "penetration.png", "feet.png")
_LABEL = {"raw": "raw", "refined": "refined"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    _plt().close(fig)
    return path


def plot_root_height(raw, refined, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 3.4), layout="constrained")
    for role, rep in (("raw", raw), ("refined", refined)):
        t = np.arange(rep.frames) / rep.fps
        for c, name in enumerate(rep.characters):
            color = role_color(role, c)
            ax.plot(t, rep.root_height_m[:, c], color=color, lw=1.5, label=f"{name} pelvis ({role})")
            ax.plot(t, rep.lowest_point_m[:, c], color=color, lw=1.0, ls="--", label=f"{name} lowest point ({role})")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="time (s)", ylabel="height (m)", title="root height: raw vs refined")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    return _save(fig, path)


def plot_penetration(raw, refined, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 3.6), layout="constrained")
    for role, rep in (("raw", raw), ("refined", refined)):
        t = np.arange(rep.frames) / rep.fps
        gap = max(1, int(round(0.5 * rep.fps)))
        series = [(f"{name} self ({role})", rep.self_penetration_m[:, c], rep.self_worst_pair[:, c],
                   role_color(role, c), "-") for c, name in enumerate(rep.characters)]
        if rep.inter_penetration_m is not None:
            series.append((f"inter-character ({role})", rep.inter_penetration_m, rep.inter_worst_pair,
                           role_color(role, len(rep.characters)), ":"))
        for label, rho, worst, color, ls in series:
            ax.plot(t, rho * 100.0, color=color, ls=ls, lw=1.4, label=label)
            for p in find_peaks(rho, 0.01, gap):
                ax.plot(t[p], rho[p] * 100.0, "o", color=color, ms=5, mec="k", mew=0.5)
                name = rep.pair_name(int(worst[p]))
                if name:
                    ax.annotate(f"{name[1]}–{name[3]}", (t[p], rho[p] * 100.0), textcoords="offset points",
                                xytext=(3, 4), fontsize=7)
    ax.axhline(1.0, color="0.6", ls=":", lw=1, label="1 cm")
    ax.set(xlabel="time (s)", ylabel="penetration ρ_t (cm)", title="penetration depth ρ_t: raw vs refined "
                                                                   "(peaks marked)")
    ax.set_ylim(bottom=0.0)
    ax.legend(loc="upper right", fontsize=7)
    return _save(fig, path)


def plot_feet(raw, refined, path: Path) -> Path:
    plt = _plt()
    n = max(1, len(raw.foot_names))
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.3 * n), squeeze=False, sharex=True, layout="constrained")
    for role, rep, band in (("raw", raw, (0.0, 0.5)), ("refined", refined, (0.5, 1.0))):
        t = np.arange(rep.frames) / rep.fps
        for f, (cname, body) in enumerate(rep.foot_names[:n]):
            color = role_color(role, rep.characters.index(cname))
            for k, (values, scale) in enumerate(((rep.foot_lowest_m[:, f], 100.0), (rep.foot_speed_m_s[:, f], 1.0))):
                ax = axes[f, k]
                ax.plot(t, values * scale, color=color, lw=1.3, label=_LABEL[role])
                ax.fill_between(t, band[0], band[1], where=rep.foot_stance[:, f], transform=ax.get_xaxis_transform(),
                                color=color, alpha=0.18, lw=0, label=f"contact ({role})")
            hop = rep.foot_chatter[:, f]  # a planted foot disturbed inside its stance
            axes[f, 1].plot(t[hop], rep.foot_speed_m_s[hop, f], "o", mfc="none", color=color, ms=5,
                            label=f"chatter ({role})")
            axes[f, 0].set_ylabel(f"{cname}/{body}\nheight (cm)", fontsize=8)
            axes[f, 1].set_ylabel("horizontal speed (m/s)", fontsize=8)
    axes[0, 1].axhline(raw.skate_speed_m_s, color="0.5", ls=":", lw=1)
    axes[0, 0].set_title("foot height (lowest point): contact frames shaded", fontsize=9)
    axes[0, 1].set_title("foot horizontal speed: contact frames shaded, chatter circled", fontsize=9)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=2)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    return _save(fig, path)


def write_compare_plots(raw, refined, out_dir: Path) -> list[Path]:
    """Write COMPARE_PLOTS into out_dir (which must exist); returns their paths."""
    out_dir = Path(out_dir)
    return [plot_root_height(raw, refined, out_dir / COMPARE_PLOTS[0]),
            plot_penetration(raw, refined, out_dir / COMPARE_PLOTS[1]),
            plot_feet(raw, refined, out_dir / COMPARE_PLOTS[2])]
