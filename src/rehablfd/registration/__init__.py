"""Patient registration with the robot's wrist camera (issue 8; docs/registration.md).

Layers: pure OpenCV/numpy math (:mod:`handeye`, :mod:`markers`, :mod:`charuco`, :mod:`skeleton`,
:mod:`fusion`, :mod:`trunk_watch`), the simulated wrist camera (:mod:`sim_scene`,
:mod:`sim_calibration`, :mod:`sim_register`) and the hardware capture (:mod:`live`).
"""
