"""Patient registration with the robot's wrist camera (issue 8; docs/registration.md).

Layers: pure OpenCV/numpy math (:mod:`handeye`, :mod:`markers`, :mod:`charuco`, :mod:`skeleton`,
:mod:`arm_axes`, :mod:`fusion`, :mod:`trunk_watch`), the camera protocol (:mod:`camera`) and the one
view loop that takes any camera behind it (:mod:`views`), and the real camera on the UR5e
(:mod:`live`). The simulated camera is :mod:`rehablfd.sim.cameras.wrist` (registration imports no
simulation).
"""
