"""Render cost per frame of the synthetic generator, capsule body vs human (anny) body.

Per frame [ms]: ``parts`` (the capsule primitives and the joint centres), ``skin`` (the human
mesh's linear blend skinning and its COCO surface keypoints), ``upload`` (the mesh into MuJoCo's
model, its normals, and to the GL context) and ``render`` (colour + depth), 640x480, 20 frames of
shoulder abduction; plus the one-off build of a phenotype's body [s]. docs/perception.md quotes it.

    MUJOCO_GL=egl PYTHONPATH=src .venv/bin/python scripts/measure_render_cost.py
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> int:
    from rehablfd.sim.bodies.human import PHENOTYPES, human_body
    from rehablfd.sim.cameras.recording.generator import DemoConfig, Demonstration
    from rehablfd.sim.cameras.scene import SceneRenderer

    t = time.perf_counter()
    human_body(PHENOTYPES["male_177"])
    print(f"human body build (male_177, anny cache warm): {time.perf_counter() - t:.1f} s")
    for body in ("capsules", "human"):
        cfg = DemoConfig(
            exercise="shoulder_abduction",
            body=body,
            duration_s=2.0,
            fps=10.0,
            phenotype=PHENOTYPES["male_177"] if body == "human" else None,
        )
        d = Demonstration(cfg)
        parts0, _ = d._parts(0)
        scene = SceneRenderer(parts0, d.camera, d._meshes(0)[0] if body == "human" else ())
        tp = ts = tu = tr = 0.0
        for k in range(d.n_frames):
            a = time.perf_counter()
            parts, _ = d._parts(k)
            b = time.perf_counter()
            meshes = d._meshes(k)[0] if body == "human" else ()
            c = time.perf_counter()
            for m in meshes:
                scene.set_mesh(m.name, m.vertices)
            e = time.perf_counter()
            scene.pose(parts)
            scene.render()
            f = time.perf_counter()
            tp, ts, tu, tr = tp + b - a, ts + c - b, tu + e - c, tr + f - e
        n = d.n_frames
        print(
            f"{body:8s} ms/frame: parts {1e3 * tp / n:.1f}  skin {1e3 * ts / n:.1f}  "
            f"upload {1e3 * tu / n:.1f}  render {1e3 * tr / n:.1f}"
        )
        scene.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
