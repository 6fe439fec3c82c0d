"""The terminal display of an experiment's runs while they run (stderr; the results never depend on it)."""

from __future__ import annotations

import sys
import time
from typing import Any

__all__ = ["Display"]


class Display:
    """One line per running run and the overall progress: live on a terminal, a plain log otherwise."""

    def __init__(self, n_runs: int, n_done: int) -> None:
        self.n_runs, self.n_done = n_runs, n_done
        self.running: dict[int, tuple[str, dict[str, Any]]] = {}
        self.ended: set[int] = set()  # late progress messages of finished runs are ignored
        self.t0, self.last_log = time.monotonic(), 0.0
        self.live = None
        if sys.stderr.isatty():
            try:
                from rich.console import Console
                from rich.live import Live

                self.live = Live(console=Console(stderr=True), refresh_per_second=4, transient=True)
                self.live.start()
            except ImportError:
                self.live = None

    def update(self, key: int, label: str, p: dict[str, Any]) -> None:
        if key in self.ended:
            return
        self.running[key] = (label, p)
        self._show()

    def finished(self, key: int) -> None:
        self.running.pop(key, None)
        self.ended.add(key)
        self.n_done += 1
        self._show(force=True)

    def _fraction(self) -> float:
        partial = sum(p["epoch"] / max(p["epochs"], 1) for _, p in self.running.values())
        return (self.n_done + partial) / max(self.n_runs, 1)

    def _eta(self) -> str:
        frac, elapsed = self._fraction(), time.monotonic() - self.t0
        if frac < 0.02:  # too early: start-up (a Ray cluster, say) would dominate the estimate
            return "?"
        left = elapsed * (1 - frac) / frac
        return f"{int(left // 60)}m{int(left % 60):02d}s"

    def _lines(self) -> list[str]:
        lines = [f"{label:<16} epoch {p['epoch']:5d}/{p['epochs']:<5} goals {p['goals']:2d}  "
                 f"competence {p['competence']:.2f}" for _, (label, p) in sorted(self.running.items())]
        lines.append(f"runs finished {self.n_done}/{self.n_runs}  overall {100 * self._fraction():5.1f}%  "
                     f"time left ~{self._eta()}")
        return lines

    def _show(self, force: bool = False) -> None:
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text("\n".join(self._lines())))
        elif force or time.monotonic() - self.last_log > 30:
            self.last_log = time.monotonic()
            print(self._lines()[-1], file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()
        print(f"runs finished {self.n_done}/{self.n_runs} in {time.monotonic() - self.t0:.0f} s", file=sys.stderr)
