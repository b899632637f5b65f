"""Start ``rehab emulate-ur5e`` in a subprocess on a free loopback address, for tests that drive
it with the real ur_rtde. A subprocess, because ur_rtde's constructors and pacing hold the GIL
while they wait: an emulator thread in the test's own process would not get to answer.

Every emulator started here stops itself: ``--idle-timeout`` (a few seconds), SIGTERM on exit,
then SIGKILL after a deadline; the exit status and the last output are kept for the asserts.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rehablfd.backends.ur5e.emulator.server import free_loopback_host

STARTUP_DEADLINE_S = 30.0
STOP_DEADLINE_S = 10.0
PORTS = (30004, 29999, 30003)


@dataclass
class Emulator:
    host: str
    proc: subprocess.Popen[str]
    stats_path: Path
    output: list[str] = field(default_factory=list)
    returncode: int | None = None

    def stats(self) -> dict:
        return json.loads(self.stats_path.read_text(encoding="utf-8"))

    reader: threading.Thread | None = None

    @property
    def text(self) -> str:
        return "".join(self.output)

    def stop(self) -> int:
        """SIGTERM, wait, SIGKILL as a last resort; the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=STOP_DEADLINE_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=STOP_DEADLINE_S)
        return self._finish()

    def wait_exit(self, timeout: float) -> int | None:
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return self._finish()

    def _finish(self) -> int:
        if self.reader is not None:
            self.reader.join(STOP_DEADLINE_S)
        self.returncode = self.proc.returncode
        return self.returncode


def emulator_env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("MUJOCO_GL", "egl")
    return env


@contextlib.contextmanager
def running_emulator(tmp_path: Path, *args: str, idle_timeout: float = 8.0) -> Iterator[Emulator]:
    """``rehab emulate-ur5e --host <free 127.0.0.x> ARGS`` until the block ends."""
    host = free_loopback_host()
    stats = tmp_path / f"emulator-stats-{host}.json"
    cmd = [
        sys.executable,
        "-m",
        "rehablfd.cli.main",
        "emulate-ur5e",
        "--host",
        host,
        "--idle-timeout",
        str(idle_timeout),
        "--stats-out",
        str(stats),
        *args,
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        env=emulator_env(),
        cwd=tmp_path,
    )
    emu = Emulator(host, proc, stats)
    serving = threading.Event()

    def pump() -> None:  # the emulator's output, line by line, until it exits
        assert proc.stdout is not None
        for line in proc.stdout:
            emu.output.append(line)
            if "serving a UR5e" in line:
                serving.set()

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    try:
        end = time.monotonic() + STARTUP_DEADLINE_S
        while not serving.wait(0.05):
            if proc.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"emulator did not start: {''.join(emu.output)}")
        emu.reader = reader
        yield emu
    finally:
        if emu.returncode is None:
            emu.stop()
