"""Progress callback type (stand-in until the shared host layer provides it)."""

from __future__ import annotations

import sys
from typing import Callable

Progress = Callable[..., None]


def silent(stage: str, done: int = 0, total: int = 0) -> None:
    """The progress callback that reports nothing."""


class tqdm_progress:  # noqa: N801 - stand-in for the shared context manager
    """Context manager yielding a Progress that draws one tqdm bar per stage."""

    def __enter__(self):
        from tqdm import tqdm

        self.bars = {}

        def progress(stage: str, done: int = 0, total: int = 0) -> None:
            if total == 0:
                print(stage, file=sys.stderr)
                return
            bar = self.bars.get(stage)
            if bar is None:
                bar = self.bars[stage] = tqdm(total=total, desc=stage, leave=False, file=sys.stderr)
            bar.update(done - bar.n)
            if done >= total:
                bar.close()

        return progress

    def __exit__(self, *exc):
        for bar in self.bars.values():
            bar.close()
        return False
