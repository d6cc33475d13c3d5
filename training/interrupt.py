"""Stop training cleanly on SIGINT (Ctrl-C) or SIGTERM.

Inside ``with StopOnSignal() as stop:`` the first SIGINT or SIGTERM only records the
signal (``stop.received``); :class:`StopTrainingCallback` then ends ``model.learn`` at
the next environment step, so the caller can save the model and exit with a one-line
message. A second signal raises ``KeyboardInterrupt`` at once (the user insists). On
leaving the block the previous handlers are put back. Outside the main thread (where
Python cannot install handlers) it does nothing.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)

EXIT_CODES: dict[str, int] = {"SIGINT": 130, "SIGTERM": 143}
"""Exit status of a run stopped by each signal (128 + its number, the shell's rule)."""


class StopOnSignal:
    """Context manager recording the first SIGINT/SIGTERM (module docstring)."""

    def __init__(self) -> None:
        self.received: str | None = None
        """Name of the first signal received ("SIGINT", "SIGTERM"), or None."""
        self._previous: dict[signal.Signals, Any] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        del frame
        if self.received is not None:
            raise KeyboardInterrupt(f"second {signal.Signals(signum).name}")
        self.received = signal.Signals(signum).name

    def __enter__(self) -> StopOnSignal:  # noqa: PYI034 (typing.Self needs Python 3.11)
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 tb: TracebackType | None) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


class StopTrainingCallback(BaseCallback):
    """Ends ``model.learn`` at the next step once ``stop.received`` is set."""

    def __init__(self, stop: StopOnSignal, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.stop = stop

    def _on_step(self) -> bool:
        return self.stop.received is None
