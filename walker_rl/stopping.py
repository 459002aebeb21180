"""``StopRequest``: SIGINT/SIGTERM end a training run cleanly, between collector batches."""

from __future__ import annotations

import signal
import threading


class StopRequest:
    """SIGINT/SIGTERM ask the loop to stop after the current collector batch.

    A second SIGINT also skips the batch's remaining updates (their credit is checkpointed,
    so a resume still makes them). Neither raises, so no Ctrl-C cuts the final saving short,
    and none lands inside torch or tensordict mid-call, where it can leave modules half
    swapped and turn into another error.
    """

    def __init__(self) -> None:
        self.signal: str | None = None
        self.now = False
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame) -> None:
        if self.signal is not None and signum == signal.SIGINT:
            self.now = True
        else:
            self.signal = signal.Signals(signum).name

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
