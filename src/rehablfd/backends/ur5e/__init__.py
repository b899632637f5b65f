"""The real UR5e behind the backend interface, and an emulator of its controller (docs/robot.md).

| module | what |
|---|---|
| ``rtde`` | the backend: ur_rtde's control and receive interfaces at 500 Hz |
| ``interfaces``, ``connect``, ``config`` | the client's protocols, connecting and its checks, the robot's settings |
| ``conversions``, ``drift`` | units and frames on the wire, the F/T sensor's drift check |
| ``emulator`` | the controller's side of the wire, backed by the MuJoCo world (``rehab emulate-ur5e``) |
"""
