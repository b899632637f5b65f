"""The wrist camera in simulation: its scene, calibration board, the patient's look, registration
views and the trunk watch (docs/registration.md)."""
