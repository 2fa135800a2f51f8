"""A small progress bar on stderr: shown only on a terminal, and only for work that lasts."""

import sys
import time


class Progress:
    """Call :meth:`update` with the number of items done; :meth:`close` at the end.

    Nothing is drawn unless stderr is a terminal and ``delay`` seconds have passed.
    """

    def __init__(self, total, label="", delay=2.0, stream=None):
        self.total = max(int(total), 1)
        self.label = label
        self.delay = delay
        self.stream = stream or sys.stderr
        self.start = time.monotonic()
        self.shown = False
        self.tty = self.stream.isatty()
        self._last = 0.0

    def update(self, done):
        if not self.tty:
            return
        now = time.monotonic()
        if now - self.start < self.delay or (now - self._last < 0.2 and done < self.total):
            return
        self._last = now
        self.shown = True
        width = 30
        filled = int(width * done / self.total)
        left = (now - self.start) / max(done, 1) * (self.total - done)
        self.stream.write(f"\r{self.label}[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total}, "
                          f"{left:4.0f} s left ")
        self.stream.flush()

    def close(self):
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
