"""``rehab simulate EXERCISE.json --mode M --scenario S --out DIR``: one simulated session."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rehablfd.cli import _args

HELP = (
    "Run an exercise on the simulated UR5e (MuJoCo) with a simulated patient and a scenario "
    "(nominal, orthogonal-push, hard-push, spasm, resistive-bursts, rom-block, tremor, fatigue); "
    "writes DIR/summary.json, the 500 Hz log, the ground truth and figures."
)


def registration_choice(text: str) -> bool | str:
    """``true``/``false`` or ``camera`` (for ``--registration``)."""
    if text.strip().lower() == "camera":
        return "camera"
    try:
        return true_false(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected true, false or camera, got {text!r}") from None


def true_false(text: str) -> bool:
    from rehablfd.errors import ParameterError

    t = text.strip().lower()
    if t in ("true", "yes", "1", "on"):
        return True
    if t in ("false", "no", "0", "off"):
        return False
    raise ParameterError(f"expected true or false, got {text!r}")


#: ``--set`` names that go to the mode (eq. 4), all numbers
MODE_SETTINGS = ("alpha", "eps", "eps_min", "gamma")
#: ControllerParams fields ``--set`` cannot give: the mode is --mode, tau the exercise's duration
_NOT_SETTABLE = ("mode", "tau")


def settable_types() -> dict[str, Any]:
    """Every ``--set`` name and the type its value is parsed as (from ControllerParams' fields)."""
    import typing

    from rehablfd.control.params import ControllerParams

    hints = typing.get_type_hints(ControllerParams)
    out: dict[str, Any] = {name: float for name in MODE_SETTINGS}
    out.update(
        {
            name: hints[name]
            for name in ControllerParams.__dataclass_fields__
            if name not in _NOT_SETTABLE
        }
    )
    return out


def _parse_value(name: str, kind: Any, text: str) -> object:
    """``text`` as a value of ``kind``: an int field takes an integer, a 3-vector field one number or
    three separated by commas, a Literal field one of its words, anything else a number."""
    import typing

    from rehablfd.errors import ParameterError

    value = text.strip()
    if kind is int:
        try:
            return int(value)
        except ValueError:
            raise ParameterError(f"--set {name}: expected an integer, got {text!r}") from None
    if typing.get_origin(kind) is typing.Literal:
        choices = typing.get_args(kind)
        if value not in choices:
            raise ParameterError(
                f"--set {name}: expected one of {', '.join(map(str, choices))}, got {text!r}"
            )
        return value
    parts = [v.strip() for v in value.split(",")] if typing.get_origin(kind) is tuple else [value]
    try:
        numbers = [float(v) for v in parts]
    except ValueError:
        what = (
            "a number or 3 numbers separated by commas"
            if len(parts) > 1 or kind is not float
            else "a number"
        )
        raise ParameterError(f"--set {name}: expected {what}, got {text!r}") from None
    if typing.get_origin(kind) is tuple:
        if len(numbers) not in (1, 3):
            raise ParameterError(
                f"--set {name}: expected 1 or 3 numbers (the diagonal), got {len(numbers)}"
            )
        return numbers[0] if len(numbers) == 1 else tuple(numbers)
    return numbers[0]


def controller_setting(text: str) -> tuple[str, object]:
    """``--set NAME=VALUE``: a controller parameter, its value typed by the field it sets
    (``violation_steps=3`` an int, ``a_stiff=0.001,0.001,0.002`` a diagonal). Ranges are checked
    by :class:`~rehablfd.control.params.ControllerParams` itself."""
    from rehablfd.errors import ParameterError

    if "=" not in text:
        raise ParameterError(f"--set: expected NAME=VALUE, got {text!r}")
    key, value = (part.strip() for part in text.split("=", 1))
    if not key:
        raise ParameterError(f"--set: empty NAME in {text!r}; expected NAME=VALUE")
    if key in _NOT_SETTABLE:
        raise ParameterError(
            f"--set {key}: not a setting (the mode is --mode, tau the exercise's duration)"
        )
    types = settable_types()
    if key not in types:
        raise ParameterError(
            f"--set: unknown controller parameter {key!r}; expected one of {', '.join(sorted(types))}"
        )
    return key, _parse_value(key, types[key], value)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("exercise", type=Path, help="exercise JSON (rehab learn)")
    p.add_argument(
        "--mode", default=None, help="passive | assisted | resistive (default: the scenario's)"
    )
    _args.add_simulated_patient_options(p)
    p.add_argument(
        "--trunk-lean-deg",
        type=float,
        default=0.0,
        metavar="DEG",
        help="forward trunk lean [deg], -30..45 (default 0)",
    )
    p.add_argument(
        "--scenario",
        default="nominal",
        help="patient scenario: nominal, orthogonal-push, hard-push, spasm, resistive-bursts, rom-block, "
        "tremor or fatigue (default nominal)",
    )
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="seed of the patient and the sensor noise, an integer >= 0 (default 0)",
    )
    p.add_argument(
        "--out", type=_args.path, required=True, help="output directory (created if missing)"
    )
    _args.add_force_option(p)
    p.add_argument(
        "--calibration",
        default="auto",
        metavar="MODEL.json|auto|none",
        help="GMR force model (rehab calibrate) for the safety corridor; 'auto' (default) "
        "uses the exercise's own model or else calibrates on the simulated patient "
        "first (3 guided repetitions); 'none' runs without a corridor",
    )
    p.add_argument(
        "--corridor-k",
        type=_args.positive_float,
        default=5.0,
        help="corridor half-width [sigma], > 0 (default 5)",
    )
    p.add_argument(
        "--db",
        type=_args.path,
        default=None,
        help="also record the session in this session database",
    )
    p.add_argument(
        "--registration",
        type=registration_choice,
        default=True,
        metavar="true|false|camera",
        help="true (default): the simulated patient's true body frame and limb length; camera: "
        "estimate both with the simulated wrist camera (skeleton + ArUco handle, 4 views) and "
        "report the registration errors; false: assume an upright patient facing forward",
    )
    p.add_argument(
        "--unscaled", action="store_true", help="do not scale the path to the limb length"
    )
    _args.add_pace_options(p)
    p.add_argument(
        "--repetitions", type=int, default=None, help="repetitions, >= 1 (default: the scenario's)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="any other controller parameter (e.g. --set gamma=0.02 --set deadband=1)",
    )
    _args.add_strap_option(p)
    _args.add_rom_option(p)
    _args.add_placement_option(p)
    p.add_argument("--no-plots", action="store_true", help="skip the figures")


def _model(
    args: argparse.Namespace, exercise: Any, mode: str, limb: float, overrides: dict[str, Any]
) -> Any:
    from rehablfd.experiments.calibration import calibrate
    from rehablfd.files import file_sha256
    from rehablfd.learning.exercise import load_calibration

    choice = str(args.calibration)
    if choice == "none":
        return None
    if choice != "auto":  # rehab run's check, for the simulated patient (no patient id)
        return load_calibration(Path(choice), None, file_sha256(args.exercise))
    if getattr(exercise, "force_model", None) is not None:
        return exercise.force_model
    print(f"calibrating the corridor on the simulated patient ({mode}, L = {limb:.2f} m) ...")
    return calibrate(
        exercise,
        mode=mode,
        limb_length=limb,
        trunk_yaw_deg=args.trunk_yaw_deg,
        seed=args.seed,
        joint_holds=_holds(args, exercise, limb),
        placement=args.placement,
        **overrides,
    )


def _holds(args: argparse.Namespace, exercise: Any, limb: float) -> dict[str, float | None] | None:
    """The ``--strap`` options as ``joint_holds``, ``auto`` resolved from the exercise's path."""
    return _args.resolve_straps(_args.straps(args.strap), exercise, limb)


def run(args: argparse.Namespace) -> int:
    from rehablfd.control.modes import mode_from_name
    from rehablfd.errors import ParameterError
    from rehablfd.experiments.kinematics import main_joint_for
    from rehablfd.experiments.outputs import write_session_outputs
    from rehablfd.experiments.scenarios import get_scenario
    from rehablfd.experiments.session import SimulationSpec, simulate
    from rehablfd.learning.exercise import load_exercise
    from rehablfd.runtime.log import Outcome

    exercise = load_exercise(args.exercise)
    scenario = get_scenario(args.scenario)
    mode = args.mode or scenario.default_mode
    limb = args.limb_length if args.limb_length is not None else exercise.dmp.limb_length
    scenario.check_offered(
        main_joint_for(exercise.name),
        _holds(args, exercise, limb) or {},  # before any work
        mode_from_name(mode).name,
    )
    overrides: dict[str, Any] = dict(controller_setting(s) for s in args.set)
    if args.alpha is not None:
        if mode.strip().lower() != "passive":
            raise ParameterError(f"--alpha: only the passive mode takes alpha, not {mode!r}")
        overrides["alpha"] = args.alpha
    if args.k_restore is not None:
        overrides["k_restore"] = args.k_restore
    from rehablfd.session.plan import build_params

    build_params(
        mode, exercise.dmp.tau, overrides
    )  # a refused parameter stops here: no work, no file, no session
    from rehablfd.sim.patient import PatientSpec

    scaled_path = exercise.dmp.reference_path(limb)  # the limb length, checked as the session will
    PatientSpec(
        limb_length=limb, trunk_yaw_deg=args.trunk_yaw_deg, trunk_lean_deg=args.trunk_lean_deg
    )
    if not args.unscaled:  # the unscaled baseline asks for more than the patient's reach on purpose
        from rehablfd.patients.feasibility import check_reference, patient_arm

        check_reference(scaled_path, patient_arm(limb, rom=_args.rom(args.rom)))
    calibration_file = Path(args.calibration) if args.calibration not in ("auto", "none") else None
    # a calibration file is checked before the output is claimed (a refused input writes nothing);
    # a calibration on the simulated patient is work, done after
    model = _model(args, exercise, mode, limb, overrides) if calibration_file is not None else None
    _args.claim_out_dir(args.out, args.force, keep=(args.db, args.exercise, calibration_file))
    if calibration_file is None:
        model = _model(args, exercise, mode, limb, overrides)
    store = writer = None
    if args.db is not None:
        from rehablfd.store import SessionStore

        store = SessionStore.open(args.db)
        # the session's row is written with its first control step: a run refused before it leaves none
        writer = store.start_session(
            mode=mode, params=dict(overrides), backend="mujoco", scenario=args.scenario, defer=True
        )
    try:
        spec = SimulationSpec(
            mode=mode,
            limb_length=limb,
            trunk_yaw_deg=args.trunk_yaw_deg,
            trunk_lean_deg=args.trunk_lean_deg,
            scenario=args.scenario,
            seed=args.seed,
            corridor=model,
            corridor_k=args.corridor_k,
            registration=args.registration,
            scaled=not args.unscaled,
            repetitions=args.repetitions,
            joint_holds=_holds(args, exercise, limb),
            rom=_args.rom(args.rom),
            placement=args.placement,
            params=overrides,
        )
        session = simulate(exercise, spec, sink=writer)
        if writer is not None:
            outcome = (
                session.result.outcome
                if session.result.outcome != Outcome.TIMEOUT
                else Outcome.ABORTED
            )
            summary = {k: v for k, v in session.summary.items() if k != "events"}
            writer.finish(outcome, session.result.halt_reason, summary)
            session.summary["session_id"] = writer.session_id
    except BaseException as exc:
        if (
            writer is not None
        ):  # Ctrl-C: interrupted, else aborted; the summary from the log written so far
            writer.finish_after(exc)
        raise
    finally:
        if store is not None:
            store.close()
    written = write_session_outputs(session, args.out, plots=not args.no_plots)
    sm = session.summary
    rmse = sm["reproduction_rmse_m"]
    rmse_txt = f"; path RMSE {100 * rmse:.2f} cm" if rmse is not None else ""
    reason = f" ({sm['halt_reason']})" if sm["halt_reason"] else ""
    print(
        f"{sm['exercise']} / {sm['mode']} / {sm['scenario']}: {sm['outcome']}{reason} after "
        f"{sm['duration_s']:.2f} s{rmse_txt}"
    )
    print(
        f"  reach ratio {sm['reach_ratio']:.3f} (demonstration {sm['reach_ratio_demo']:.3f}); "
        f"reversals {sm['reversals']}; overruns {sm['overruns']}"
    )
    print(f"wrote {len(written)} files to {args.out}")
    return 0
