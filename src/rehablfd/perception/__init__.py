"""Perception: an RGB-D recording of a therapist -> the body-frame 6-DoF wrist trajectory (paper §III-A).

Entry point: :func:`rehablfd.perception.pipeline.perceive` (``rehab perceive``); docs/perception.md.

| module | what |
|---|---|
| ``frames_io``, ``sources`` (+ ``folder_format``, ``realsense_io``) | the reader interface and the readers |
| ``keypoints`` | canonical keypoints and the detector protocols (types only) |
| ``detectors`` (``mediapipe``, ``yolo``, ``hands``) | the backends (MediaPipe Pose, YOLO11n-pose ONNX, the hand crop) and their factory |
| ``observe`` | per-frame stage: detect, choose the person, hand, lift to 3D |
| ``lifting``, ``bones``, ``gaps``, ``smoothing`` | depth read-out, occlusion repair, dropouts, zero-phase filter |
| ``body_frame``, ``limbs``, ``knuckles``, ``wrist`` | body frame, joint angles and wrist frame, knuckle line |
| ``reconstruct``, ``pipeline``, ``overlay`` | the pure geometry stage, the entry point and outputs, drawing |

Rendered recordings with exact ground truth (tests, benchmarks) are made by the simulation:
:mod:`rehablfd.sim.cameras.recording`. Nothing heavy is imported here.
"""
