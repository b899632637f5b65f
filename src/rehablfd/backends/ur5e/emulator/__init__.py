"""A UR5e controller emulator on the wire: what ur_rtde 1.6.5 needs from a UR controller,
served on loopback, moving the MuJoCo UR5e (docs/robot.md, "The controller emulator").

It lives with the backends because it drives :class:`~rehablfd.backends.mujoco_ur5e.MujocoUR5eBackend`
(the simulated speedL and F/T sensor) from the commands that arrive; it imports only ``sim``,
``geometry`` and ``backends`` modules, never the runtime or the CLI.
"""

from rehablfd.backends.ur5e.emulator.controller import FAULTS, EmulatedController
from rehablfd.backends.ur5e.emulator.server import Ur5eEmulator, check_loopback

__all__ = ["FAULTS", "EmulatedController", "Ur5eEmulator", "check_loopback"]
