"""The progress bar long commands draw on stderr."""

from __future__ import annotations

import sys


class Progress:
    """A progress bar on stderr: tqdm when importable, else a small built-in one.

    Silent unless ``enabled`` (by default: stderr is a terminal).
    """

    def __init__(self, desc: str, total: float = 1.0, enabled: bool | None = None):
        self.enabled = _stderr_is_tty() if enabled is None else enabled
        self.total = total
        self.n = 0.0
        self.desc = desc
        self._bar = None
        self._last = -1
        if self.enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self._bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=False,
                                 bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}")

    def update_to(self, value: float, stage: str | None = None) -> None:
        if not self.enabled:
            return
        value = min(max(value, self.n), self.total)
        if self._bar is not None:
            if stage:
                self._bar.set_description_str(f"{self.desc}: {stage}", refresh=False)
            self._bar.update(value - self.n)
        else:
            pct = int(100 * value / self.total) if self.total else 100
            if pct != self._last:
                width = 30
                fill = int(width * pct / 100)
                label = f"{self.desc}: {stage}" if stage else self.desc
                sys.stderr.write(f"\r{label[:40]:<40} [{'#' * fill}{'.' * (width - fill)}] {pct:3d}%")
                sys.stderr.flush()
                self._last = pct
        self.n = value

    def callback(self, stage: str, fraction: float) -> None:
        self.update_to(fraction * self.total, stage)

    def close(self) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        else:
            sys.stderr.write("\r" + " " * 80 + "\r")
            sys.stderr.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False
