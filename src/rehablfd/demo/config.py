"""What ``rehab demo`` shows: its configuration, the patient's straps, the sessions it runs and
the paper's figures it is set against."""

from __future__ import annotations

from dataclasses import dataclass

from rehablfd.errors import ParameterError

#: the paper's figures (§IV) that the demo's figures are set against
PAPER = {
    "reproduction_error_cm": "1.8 (elbow) / 4.5 / 4.9",
    "reach_ratio_spread_pct": "within 4 (unscaled: 22 overshoot)",
    "rom_deviation_deg": "5.5 (worst 9)",
    "tunnel_deviation_cm": "3.7",
    "reaction_time_s": "≈0.3",
    "resistive_time_ratio": "≈2 (23 s)",
}

#: the exercises the demo can render a therapist for
EXERCISES = ("elbow_flexion", "shoulder_abduction", "shoulder_rotation")


@dataclass(frozen=True)
class DemoConfig:
    """What the demo shows. Defaults: the paper's shoulder internal-external rotation (its
    virtual-tunnel exercise), a 0.61 m therapist, a 0.53 m patient sitting turned by +15°.

    Attributes
    ----------
    exercise : str
        One of :data:`EXERCISES`.
    therapist_limb_length, patient_limb_length : float
        Shoulder-to-wrist lengths [m], 0.3-0.9.
    patient_trunk_yaw_deg : float
        The seated patient's trunk turn [deg], within ±90.
    duration_s, fps, width, height : float, float, int, int
        The rendered demonstration [s], [Hz], [px].
    backend : str
        The body keypoint detector (``'mediapipe'`` or ``'yolo'``).
    patient_id : str
        The patient the sessions are recorded for.
    k_restore : float
        Restoring stiffness towards the path [1/s] (the paper's future work; 0 = the paper's
        controller, whose orthogonal admittance lets sustained sideways force accumulate deviation).
    seed : int
        Seed of the depth noise, the sensor noise and the patient's behaviour.
    quick : bool
        A shorter clip and fewer sessions (a smoke test).
    """

    exercise: str = "shoulder_rotation"
    therapist_limb_length: float = 0.61
    patient_limb_length: float = 0.53
    patient_trunk_yaw_deg: float = 15.0
    duration_s: float = 6.0
    fps: float = 15.0
    width: int = 640
    height: int = 480
    backend: str = "mediapipe"
    patient_id: str = "DEMO-001"
    k_restore: float = 5.0
    seed: int = 0
    quick: bool = False

    def __post_init__(self) -> None:
        if self.exercise not in EXERCISES:
            raise ParameterError(f"demo exercise: unknown {self.exercise!r}")
        for name in ("therapist_limb_length", "patient_limb_length"):
            v = getattr(self, name)
            if not (0.3 <= v <= 0.9):
                raise ParameterError(f"demo {name}: {v} m is not a human arm (0.3-0.9 m)")
        if not (-90.0 <= self.patient_trunk_yaw_deg <= 90.0):  # NaN too; before any rendering
            raise ParameterError(
                f"demo patient_trunk_yaw_deg: expected within ±90 deg, got {self.patient_trunk_yaw_deg}"
            )


#: posture instructions to the simulated patient per exercise: the joints strapped during it (the
#: paper's protocol, §V: the segments not involved are fixed; as in ``rehab experiments``), each
#: ``"demonstrated"`` (at the angle the therapist held it, the median of the perceived angle:
#: :func:`rehablfd.demo.steps.strap_angles`) or ``"settled"`` (where the relaxed arm settles).
#: In shoulder rotation the upper arm is strapped as demonstrated, so that the path's circle is
#: centred on the patient's elbow: strapped where the relaxed arm falls, the patient's rotation
#: leaves the demonstrated range and the strap fights the path. In abduction the elbow is splinted
#: where it settles: free, it bends under the patient's effort and the assisted calibration times
#: out. Elbow flexion is not strapped: strapped, the perceived path is one the arm cannot follow
#: and the passive calibration halts; free, its assisted calibration times out (a known limit).
#: The figures of each choice: docs/experiments.md, "rehab demo".
HOLDS: dict[str, tuple[tuple[str, str], ...]] = {
    "shoulder_rotation": (("shoulder_abduction", "demonstrated"),),
    "shoulder_abduction": (("elbow_flexion", "settled"),),
}

#: (label, mode, scenario) of the sessions the demo runs after calibration
SESSIONS: tuple[tuple[str, str, str], ...] = (
    ("passive", "passive", "nominal"),
    ("active-assisted", "assisted", "nominal"),
    ("active-resistive", "resistive", "nominal"),
    ("passive + sudden resistive forces", "passive", "resistive-bursts"),
    ("assisted + orthogonal pushes", "assisted", "orthogonal-push"),
)
