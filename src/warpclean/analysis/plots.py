"""PNG plots of an ArtifactReport (matplotlib, Agg backend): penetration, root height, feet."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path, check_output_path
from ..errors import InputError
from .report import ArtifactReport

PLOT_FILES = ("penetration.png", "root_height.png", "feet.png")


def find_peaks(y: np.ndarray, min_height: float, min_gap: int, count: int = 5) -> list[int]:
    """Up to `count` highest local maxima above min_height, at least min_gap frames apart."""
    if y.size == 0:
        return []
    left = np.concatenate([[-np.inf], y[:-1]])
    right = np.concatenate([y[1:], [-np.inf]])
    cand = np.flatnonzero((y >= left) & (y > right) & (y > min_height))
    peaks: list[int] = []
    for i in cand[np.argsort(-y[cand], kind="stable")]:
        if all(abs(int(i) - p) >= min_gap for p in peaks):
            peaks.append(int(i))
        if len(peaks) == count:
            break
    return sorted(peaks)


def write_plots(report: ArtifactReport, out_dir, force: bool = False) -> list[Path]:
    """Write PLOT_FILES into out_dir (created if missing; existing PNGs refused unless force)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(out_dir, "plots path exists and is not a folder")
    if not out_dir.parent.exists():
        raise InputError(out_dir, f"folder {out_dir.parent} does not exist")
    if out_dir.exists():
        for name in PLOT_FILES:
            check_output_path(out_dir / name, force)
    out_dir.mkdir(exist_ok=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    time = np.arange(report.frames) / report.fps
    written = []

    def save(fig, name):
        path = out_dir / name
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        written.append(path)

    # penetration
    fig, ax = plt.subplots(figsize=(10, 3.6), layout="constrained")
    series = [(f"self {c}", report.self_penetration_m[:, i], report.self_worst_pair[:, i])
              for i, c in enumerate(report.characters)]
    if report.inter_penetration_m is not None:
        series.append(("inter", report.inter_penetration_m, report.inter_worst_pair))
    gap = max(1, int(round(0.5 * report.fps)))
    for label, rho, worst in series:
        line, = ax.plot(time, rho * 100.0, label=label, lw=1.2)
        for p in find_peaks(rho, 0.01, gap):
            ax.plot(time[p], rho[p] * 100.0, "o", color=line.get_color(), ms=5)
            name = report.pair_name(int(worst[p]))
            if name:
                ax.annotate(f"{name[1]}–{name[3]}", (time[p], rho[p] * 100.0), textcoords="offset points",
                            xytext=(3, 4), fontsize=7)
    ax.axhline(1.0, color="0.6", ls=":", lw=1, label="1 cm")
    ax.set(xlabel="time (s)", ylabel="penetration ρ_t (cm)", title=f"{report.clip}: penetration depth per frame")
    ax.legend(loc="upper right", fontsize=8)
    save(fig, "penetration.png")

    # root height
    fig, ax = plt.subplots(figsize=(10, 3.2), layout="constrained")
    for i, c in enumerate(report.characters):
        ax.plot(time, report.root_height_m[:, i], label=f"{c} pelvis", lw=1.2)
        ax.plot(time, report.lowest_point_m[:, i], label=f"{c} lowest point", lw=0.8, ls="--")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="time (s)", ylabel="height (m)", title=f"{report.clip}: root height")
    ax.legend(loc="upper right", fontsize=8)
    save(fig, "root_height.png")

    # feet: height and speed per foot, stances shaded, sliding frames marked
    n_feet = max(1, len(report.foot_names))
    fig, axes = plt.subplots(n_feet, 1, figsize=(10, 2.4 * n_feet), squeeze=False, sharex=True, layout="constrained")
    sliding = report.sliding()
    for f, (c, body) in enumerate(report.foot_names):
        ax = axes[f, 0]
        ax.plot(time, report.foot_lowest_m[:, f] * 100.0, color="tab:blue", lw=1.1, label="lowest point (cm)")
        ax.fill_between(time, 0, 1, where=report.foot_stance[:, f], transform=ax.get_xaxis_transform(),
                        color="tab:green", alpha=0.12, label="stance")
        ax.set_ylabel(f"{c}/{body}\nheight (cm)", fontsize=8)
        ax2 = ax.twinx()
        ax2.plot(time, report.foot_speed_m_s[:, f], color="tab:orange", lw=1.0, label="speed (m/s)")
        s = sliding[:, f]
        ax2.plot(time[s], report.foot_speed_m_s[s, f], "x", color="tab:red", ms=4, label="sliding")
        h = report.foot_chatter[:, f]
        ax2.plot(time[h], report.foot_speed_m_s[h, f], "o", mfc="none", color="tab:purple", ms=6, label="chatter")
        ax2.set_ylabel("speed (m/s)", fontsize=8)
        if f == 0:
            handles = ax.get_legend_handles_labels()
            handles2 = ax2.get_legend_handles_labels()
            ax.legend(handles[0] + handles2[0], handles[1] + handles2[1], loc="upper right", fontsize=7, ncol=4)
    axes[0, 0].set_title(f"{report.clip}: feet (sliding = stance frames above {report.skate_speed_m_s:g} m/s; "
                        f"chatter = a planted foot hopping)")
    axes[-1, 0].set_xlabel("time (s)")
    save(fig, "feet.png")
    return written
