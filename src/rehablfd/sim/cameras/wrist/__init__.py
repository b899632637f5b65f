"""The wrist camera in simulation: its scene, the camera behind the registration's protocol
(:mod:`~rehablfd.sim.cameras.wrist.camera`), calibration board, the patient's look, registration views
and the trunk watch (docs/registration.md)."""
