"""Keep the native libraries' start-up chatter out of the user's terminal.

MediaPipe and TensorFlow Lite write informational lines (``W0000 ... inference_feedback_manager``,
``INFO: Created TensorFlow Lite XNNPACK delegate``) from C++ straight to file descriptor 2, where
no Python logging setting reaches them. :func:`filtered_stderr` routes fd 2 through a pipe and
forwards every line except those known-harmless ones; anything else (a real error) still appears.
"""

from __future__ import annotations

import os
import re
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: lines dropped: glog-style W/I lines from the MediaPipe graph, TFLite's delegate notice, absl's
#: "before InitializeLog" notice
NOISE = re.compile(
    rb"^(?:[WI]0000 .*(?:inference_feedback_manager|landmark_projection_calculator|gl_context)"
    rb"|INFO: Created TensorFlow Lite|WARNING: All log messages before absl::InitializeLog)"
)

#: a partial line that may become a NOISE line: held until its end of line
_MAYBE_NOISE = re.compile(rb"^(?:[WI]0000|INFO:|WARNING:)")


@contextmanager
def filtered_stderr() -> Iterator[None]:
    """Within the block, drop :data:`NOISE` lines written to fd 2 (by Python or native code)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except OSError:  # no real fd 2 (e.g. captured by a test runner): nothing to filter
        yield
        return
    read_end, write_end = os.pipe()
    os.dup2(write_end, 2)
    os.close(write_end)

    def pump() -> None:
        buf = b""
        while True:
            chunk = os.read(read_end, 4096)
            if not chunk:
                break
            *lines, buf = (buf + chunk).split(b"\n")
            for line in lines:
                if not NOISE.match(line):
                    os.write(saved, line + b"\n")
            if buf and not _MAYBE_NOISE.match(
                buf
            ):  # a partial line (a progress bar's \r): show it now
                os.write(saved, buf)
                buf = b""
        if buf and not NOISE.match(buf):
            os.write(saved, buf)
        os.close(read_end)

    thread = threading.Thread(target=pump, name="stderr-filter", daemon=True)
    thread.start()
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)  # closes the pipe's last write end: the pump sees EOF
        thread.join(timeout=2.0)
        os.close(saved)
