"""What the tests share: a child Python interrupted as an interactive one is."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from typing import Tuple


def interrupted(code: str, after: float = 1.0, timeout: float = 60) -> Tuple[int, str, str, float]:
    """Runs `code` in a child Python that prints "go" when it is ready, sends it Ctrl-C
    (SIGINT) `after` seconds later, and returns its exit code, stdout, stderr and how many
    seconds it took to end after the signal. Python leaves SIGINT ignored if it started ignored
    (a child of a shell's background job): the child takes it as an interactive Python does,
    however the tests were started."""
    child = subprocess.Popen(
        [sys.executable, "-c",
         "import signal; signal.signal(signal.SIGINT, signal.default_int_handler)\n" + code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stdout.readline().strip() == "go"
    time.sleep(after)
    child.send_signal(signal.SIGINT)
    started = time.monotonic()
    out, err = child.communicate(timeout=timeout)
    return child.returncode, out, err, time.monotonic() - started
