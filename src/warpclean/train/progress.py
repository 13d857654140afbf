"""A one-line progress bar with ETA for long jobs (stderr; a new line per update when stderr is not a terminal)."""

from __future__ import annotations

import sys
import time


def _fmt_s(s: float) -> str:
    s = max(int(s), 0)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


class ProgressBar:
    """Progress over iterations or over a time budget (whichever is known; the tighter one drives the ETA)."""

    def __init__(self, total_iterations: int | None, total_seconds: float | None, start_iteration: int = 0,
                 start_seconds: float = 0.0, enabled: bool = True, width: int = 24, stream=None):
        self.total_iterations, self.total_seconds = total_iterations, total_seconds
        self.start_iteration, self.start_seconds = start_iteration, start_seconds
        self.enabled, self.width = enabled, width
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self._last_print = 0.0

    def fraction(self, iteration: int, seconds: float) -> float:
        fracs = []
        if self.total_iterations:
            fracs.append(iteration / self.total_iterations)
        if self.total_seconds:
            fracs.append(seconds / self.total_seconds)
        return min(max(fracs), 1.0) if fracs else 0.0

    def update(self, iteration: int, seconds: float, **metrics) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not self.tty and now - self._last_print < 5.0 and iteration != self.total_iterations:
            return  # logs: a line every 5 s at most
        self._last_print = now
        frac = self.fraction(iteration, seconds)
        done_it = iteration - self.start_iteration
        elapsed = now - self.t0
        eta = elapsed / max(frac - self.fraction(self.start_iteration, self.start_seconds), 1e-9) * (1 - frac) \
            if done_it > 0 else float("nan")
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        it_txt = f"it {iteration}" + (f"/{self.total_iterations}" if self.total_iterations else "")
        parts = [f"[{bar}] {100 * frac:5.1f}%", it_txt]
        for k, v in metrics.items():
            parts.append(f"{k.replace('_', ' ')} {v:.3g}" if isinstance(v, float) else f"{k} {v}")
        parts.append(f"elapsed {_fmt_s(seconds)}")
        parts.append(f"ETA {_fmt_s(eta) if eta == eta else '--:--'}")
        line = " | ".join(parts)
        self.stream.write(("\r" + line + "\x1b[K") if self.tty else (line + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
