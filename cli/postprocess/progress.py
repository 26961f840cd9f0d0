"""How ``postprocess`` shows its progress: run lines always; frame lines as a tqdm bar on a terminal, every
25th frame otherwise."""
from __future__ import annotations

import sys


class Progress:
    """Run lines always; frame lines as a tqdm bar on a terminal, every 25th frame otherwise."""

    def __init__(self) -> None:
        self.tty = sys.stdout.isatty()
        self.bar = None
        self.frames = 0

    def __call__(self, message: str) -> None:
        is_frame = ": frame " in message
        if self.tty:
            from tqdm import tqdm
            if is_frame:
                if self.bar is None:
                    self.bar = tqdm(unit="frame", leave=False)
                self.bar.set_description(message.split(": frame")[0])
                self.bar.update(1)
                return
            if self.bar is not None:
                self.bar.close()
                self.bar = None
            print(message, flush=True)
            return
        if is_frame:
            self.frames += 1
            if self.frames % 25:
                return
        else:
            self.frames = 0
        print(message, flush=True)
