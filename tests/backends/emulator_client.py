"""A client of the emulator run as its own process (``python emulator_client.py HOST SCENARIO``):
the real ur_rtde through :class:`UrRtdeBackend`, one JSON line of results on stdout.

Its own process, because the real client can block holding the GIL, or abort (measured: a
reconnect after a dropped connection, 'double free or corruption'): the test bounds it with a
subprocess timeout instead of hanging or dying with it.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.backends.ur5e.rtde import UrRtdeBackend

#: generous for a shared 2-core machine (the robot's default is 20 ms; docs/robot.md)
MAX_PERIOD_GAP_S = 0.1
SPEED = 0.02  # [m/s] along base y


def main(host: str, scenario: str, seconds: float) -> dict:
    b = UrRtdeBackend(UrConfig(host=host, max_period_gap_s=MAX_PERIOD_GAP_S, handle_mass_kg=0.3))
    out: dict = {"scenario": scenario}
    t0 = time.monotonic()
    b.connect()
    out["connect_s"] = time.monotonic() - t0
    first = b.read()
    out["start_position"] = first.tcp_position.tolist()
    out["start_force"] = first.wrench[:3].tolist()
    if scenario == "zero":
        b.zero_ft_sensor()
        b.wait_period()
        out["zeroed_force"] = b.read().wrench[:3].tolist()
    t_start = time.monotonic()
    n = 0
    forces, stamps = [], []
    while time.monotonic() - t_start < seconds or (scenario == "hang" and n < 150):
        r = b.read()
        forces.append(r.wrench[:3].tolist())
        stamps.append(float(r.stamp))
        if r.fault:
            out["fault"] = r.fault
            out["fault_after_s"] = time.monotonic() - t_start
            out["fault_monotonic"] = time.monotonic()  # system-wide: comparable with the emulator's
            break
        b.send(np.array([0.0, SPEED, 0.0, 0.0, 0.0, 0.0]), 0.5)
        b.wait_period()
        n += 1
        if scenario == "hang" and n == 100:
            time.sleep(0.5)  # the Python process hangs: no input reaches the controller
    out["periods"] = n
    out["loop_s"] = time.monotonic() - t_start
    last = b.read()
    out["last_stamp"] = float(last.stamp)
    out["moved"] = (last.tcp_position - first.tcp_position).tolist()
    out["force_first"], out["force_last"] = forces[0], forces[-1]
    out["stamps"], out["force_z"] = (
        stamps,
        [f[2] for f in forces],
    )  # the controller's clock [s], [N]
    out["link_lost"] = b.link_lost
    if scenario == "stop" and not last.fault:
        b.stop()
        t = time.monotonic()
        while time.monotonic() - t < 1.0 and float(np.linalg.norm(b.read().tcp_twist[:3])) >= 0.001:
            b.wait_period()
        out["stop_s"] = time.monotonic() - t
    t = time.monotonic()
    b.disconnect()
    out["disconnect_s"] = time.monotonic() - t
    out["cleanup_errors"] = b.cleanup_errors
    return out


if __name__ == "__main__":
    print(
        json.dumps(
            main(sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else 1.0)
        ),
        flush=True,
    )
