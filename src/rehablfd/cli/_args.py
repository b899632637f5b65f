"""Argument types shared by the subcommands: bad numbers are usage errors (exit 2) that name the
option and the value, before any work is done or any file is written."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T", int, float)


def _checked(
    parse: Callable[[str], T], ok: Callable[[T], bool], expected: str, doc: str
) -> Callable[[str], T]:
    """An argparse ``type``: ``parse`` the text, then require ``ok``; both failures are the same
    usage error, ``expected <expected>, got '<text>'``."""

    def convert(text: str) -> T:
        try:
            value = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    convert.__doc__ = doc
    return convert


seed = _checked(
    int,
    lambda v: v >= 0,
    "an integer >= 0",
    "A random seed: an integer >= 0 (numpy refuses negative seeds).",
)
positive_int = _checked(int, lambda v: v >= 1, "an integer >= 1", "An integer >= 1.")
positive_float = _checked(
    float, lambda v: math.isfinite(v) and v > 0.0, "a finite number > 0", "A finite number > 0."
)
nonnegative_float = _checked(
    float, lambda v: math.isfinite(v) and v >= 0.0, "a finite number >= 0", "A finite number >= 0."
)
finite_float = _checked(float, math.isfinite, "a finite number", "Any finite number.")
fraction = _checked(
    float,
    lambda v: math.isfinite(v) and 0.0 < v <= 1.0,
    "a number in (0, 1]",
    "A factor in (0, 1].",
)


#: written into every output directory a command claims: ``--force`` replaces only directories
#: that carry it (never a folder of the user's own files)
OUTPUT_MARK = ".rehab-output"
#: SQLite's companions of a database file, kept with it
_DB_COMPANIONS = ("-wal", "-shm", "-journal")


def add_force_option(p: argparse.ArgumentParser) -> None:
    """``--force``: the one rule for outputs that exist already (:func:`claim_out_dir`,
    :func:`claim_out_files`; docs/reliability.md, "Outputs")."""
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an output that exists: a file is overwritten, a directory written by rehab is "
        "emptied first (a session database in it is kept); without --force an existing output "
        "is refused",
    )


def claim_out_dir(
    path: Path, force: bool = False, option: str = "--out", keep: tuple[Path | None, ...] = ()
) -> None:
    """Claim the output directory now, before any work: the one rule for outputs.

    A new or empty directory is created or used; one with files in it is refused unless
    ``force``, which empties it first (only a directory marked :data:`OUTPUT_MARK`, i.e. written
    by rehab), so no earlier run's file survives beside the new ones; the files in ``keep``
    (a session database, with its ``-wal``/``-shm``) stay. A path that cannot be a directory (an
    existing file, a file on the way, no permission) fails at once, not after a session's run.
    """
    from rehablfd.errors import InputFileError

    if path.exists() and not path.is_dir():
        raise InputFileError(f"{option} {path}: exists and is not a directory")
    entries = sorted(e for e in path.iterdir() if e.name != OUTPUT_MARK) if path.is_dir() else []
    if entries and not force:
        raise InputFileError(
            f"{option} {path}: exists and is not empty; give --force to replace it, "
            "or another directory"
        )
    if entries:
        if not (path / OUTPUT_MARK).is_file():
            raise InputFileError(
                f"{option} {path}: not a directory rehab wrote (no {OUTPUT_MARK} in it); "
                "--force replaces only those: give a new or empty directory"
            )
        kept = {k.resolve() for k in keep if k is not None}
        kept |= {Path(f"{k}{c}") for k in set(kept) for c in _DB_COMPANIONS}
        for entry in entries:
            here = entry.resolve()
            if not any(
                k == here or k.is_relative_to(here) for k in kept
            ):  # a kept file, or a folder holding one
                _remove(entry, option)
    try:
        path.mkdir(parents=True, exist_ok=True)
        (path / OUTPUT_MARK).write_text(
            "written by rehab-lfd; --force may replace this directory\n"
        )
    except OSError as exc:
        raise InputFileError(
            f"{option} {path}: cannot create the output directory ({exc.strerror})"
        ) from None


def claim_out_files(
    paths: tuple[Path | None, ...],
    force: bool = False,
    option: str = "--out",
    inputs: tuple[Path | None, ...] = (),
) -> None:
    """Claim output files now, before any work: the one rule for outputs (:func:`claim_out_dir`).

    ``paths`` are every file the command may write (the first is the one ``option`` names,
    then its companions, e.g. ``MODEL.png`` beside ``MODEL.json``). One that exists is refused
    unless ``force``, which removes them all first, so that no companion of an earlier run
    (a figure this run does not draw) survives. Each folder must exist or be creatable. An
    output that is one of the command's ``inputs`` is refused, ``force`` or not.
    """
    from rehablfd.errors import InputFileError

    files = [p for p in paths if p is not None]
    sources = {i.resolve() for i in inputs if i is not None}
    for f in files:
        if f.resolve() in sources:
            raise InputFileError(
                f"{option} {f}: is also an input of this command; write the output elsewhere"
            )
    for f in files:
        check_out_file(f, option)
    existing = [f for f in files if f.exists() or f.is_symlink()]
    if existing and not force:
        names = ", ".join(str(f) for f in existing)
        raise InputFileError(
            f"{option} {files[0]}: {names} exist{'s' if len(existing) == 1 else ''} already; "
            "give --force to replace, or another name"
        )
    for f in existing:
        _remove(f, option)


def _remove(entry: Path, option: str) -> None:
    import shutil

    from rehablfd.errors import InputFileError

    try:
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()
    except OSError as exc:
        raise InputFileError(
            f"{option}: cannot remove {entry} to replace it ({exc.strerror})"
        ) from None


def make_out_dir(path: Path, option: str = "--out") -> None:
    """Create the output directory now, before any work, so that a path that cannot be one (an
    existing file, a file on the way, no permission) fails at once, not after a session's run.
    Leaves what is in it (use :func:`claim_out_dir` for a command's output)."""
    from rehablfd.errors import InputFileError

    if path.exists() and not path.is_dir():
        raise InputFileError(f"{option} {path}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(
            f"{option} {path}: cannot create the output directory ({exc.strerror})"
        ) from None


def check_out_file(path: Path, option: str = "--out") -> None:
    """Fail now, before any work, when ``path`` cannot be the file to write: it is a directory, or
    its folder cannot be created (a file on the way, no permission)."""
    from rehablfd.errors import InputFileError

    if path.is_dir():
        raise InputFileError(f"{option} {path}: is a directory, expected a file name")
    for parent in reversed(path.parents):
        if parent.exists() and not parent.is_dir():
            raise InputFileError(f"{option} {path}: {parent} is not a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(
            f"{option} {path}: cannot create the folder {path.parent} ({exc.strerror})"
        ) from None


def path(text: str) -> Path:
    """A path that is not empty (``Path("")`` would silently be the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


def host(text: str) -> str:
    """``--host``: the UR controller's IPv4/IPv6 address or host name
    (:func:`rehablfd.backends.ur5e.config.check_host`)."""
    from rehablfd.backends.ur5e.config import check_host
    from rehablfd.errors import ParameterError

    try:
        return check_host(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("host: ")) from None


def patient_id(text: str) -> str:
    """``--patient ID``: a pseudonymous patient id (:func:`rehablfd.patient_id.check_patient_id`;
    an empty id bound a calibration to no patient)."""
    from rehablfd.errors import ParameterError
    from rehablfd.patient_id import check_patient_id

    try:
        return check_patient_id(text, "expected")
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("expected: ")) from None


def strap(text: str) -> tuple[str, float | None]:
    """``--strap JOINT[=DEG]``: a simulated patient's joint held by a strap (docs/simulation.md,
    "Straps"), at DEG [deg] within the joint's range of motion, or without ``=DEG`` where the
    relaxed arm settles at the start; ``auto``: the straps the exercise's motion needs
    (:mod:`rehablfd.experiments.straps`), resolved by the command from the exercise."""
    from rehablfd.sim.patient import DEFAULT_JOINTS

    name, sep, value = text.partition("=")
    name = name.strip()
    if name == AUTO_STRAPS and not sep:
        return name, None
    ranges = {j.name: j.rom_deg for j in DEFAULT_JOINTS}
    if name not in ranges:
        raise argparse.ArgumentTypeError(
            f"unknown joint {name!r}, expected one of {', '.join(ranges)}"
        )
    if not sep:
        return name, None
    try:
        angle = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{name}: expected an angle [deg], got {value!r}"
        ) from None
    lo, hi = ranges[name]
    if not (math.isfinite(angle) and lo <= angle <= hi):
        raise argparse.ArgumentTypeError(
            f"{name}: {value} deg is outside its range of motion {lo:g}..{hi:g} deg"
        )
    return name, angle


def rom_limit(text: str) -> tuple[str, float]:
    """``--rom NAME=DEG``: one range-of-motion limit of the patient, by clinical name."""
    from rehablfd.patients.rom import LIMIT_NAMES

    name, sep, value = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or name not in LIMIT_NAMES:
        raise argparse.ArgumentTypeError(
            f"expected NAME=DEG with NAME one of {', '.join(LIMIT_NAMES)}, got {text!r}"
        )
    try:
        deg = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected degrees, got {value!r}") from None
    if not (math.isfinite(deg) and 0.0 <= deg <= 180.0):
        raise argparse.ArgumentTypeError(f"{name}: expected 0-180 degrees, got {value!r}")
    return name, deg


def add_rom_option(p: argparse.ArgumentParser) -> None:
    """``--rom NAME=DEG`` (repeatable): the patient's range of motion, checked against the scaled path
    before anything moves (:mod:`rehablfd.patients.feasibility`)."""
    from rehablfd.patients.rom import LIMIT_NAMES

    p.add_argument(
        "--rom",
        type=rom_limit,
        action="append",
        default=[],
        metavar="NAME=DEG",
        help=(
            "a limit of the patient's active range of motion (repeatable), e.g. --rom forward_flexion=90; the path "
            "is refused before any motion where it needs more (names: "
            + ", ".join(LIMIT_NAMES)
            + "; default: normal adult ranges, AAOS)"
        ),
    )


def rom(values: list[tuple[str, float]]) -> Any:
    """The ``--rom`` options as a :class:`~rehablfd.patients.rom.RangeOfMotion` (normal adult where not given)."""
    from rehablfd.errors import ParameterError
    from rehablfd.patients.rom import RangeOfMotion

    names = [n for n, _ in values]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ParameterError(f"--rom: {', '.join(twice)} given twice")
    return RangeOfMotion().with_limits(**dict(values))


#: ``--strap auto``: the straps derived from the exercise's motion
AUTO_STRAPS = "auto"


def add_simulated_patient_options(p: argparse.ArgumentParser) -> None:
    """``--limb-length L`` and ``--trunk-yaw-deg Y``: the simulated patient's size and turn."""
    p.add_argument(
        "--limb-length",
        type=float,
        default=None,
        metavar="L",
        help="the patient's shoulder-to-wrist length [m] (default: the demonstrator's)",
    )
    p.add_argument(
        "--trunk-yaw-deg",
        type=float,
        default=0.0,
        metavar="Y",
        help="simulated patient's trunk rotation [deg], within +-90 (default 0)",
    )


def add_pace_options(p: argparse.ArgumentParser) -> None:
    """``--alpha`` and ``--k-restore``: the passive pace and the restoring stiffness."""
    p.add_argument(
        "--alpha", type=float, default=None, help="passive speed factor in (0, 1] (default 0.5)"
    )
    p.add_argument(
        "--k-restore", type=float, default=None, help="restoring stiffness [1/s], 0..50 (default 0)"
    )


def add_placement_option(p: argparse.ArgumentParser) -> None:
    """``--placement fixed|auto``: where the simulated robot stands (docs/simulation.md, "Robot placement")."""
    p.add_argument(
        "--placement",
        choices=("fixed", "auto"),
        default="fixed",
        help=(
            "where the simulated UR5e stands: fixed, the built-in base pose; auto, the base (searched on a grid, "
            ">= 40 cm from the trunk) whose IK reaches the whole path with the largest margin, refused in one line "
            "when none does (default fixed)"
        ),
    )


def add_strap_option(p: argparse.ArgumentParser) -> None:
    """``--strap JOINT[=DEG]`` (repeatable; :func:`strap`, :func:`straps`), the joints named from
    the simulated patient's model."""
    from rehablfd.sim.patient import JOINT_NAMES

    p.add_argument(
        "--strap",
        type=strap,
        action="append",
        default=[],
        metavar="JOINT[=DEG]",
        help=(
            "strap a joint not involved in the exercise (repeatable): JOINT=DEG at that angle, JOINT alone where the "
            f"relaxed arm settles; joints: {', '.join(JOINT_NAMES)}; or 'auto': the joints the exercise's motion leaves "
            'still, as rehab experiments straps them (docs/simulation.md, "Straps"; e.g. elbow flexion: '
            "shoulder_abduction and shoulder_flexion; shoulder rotation: shoulder_abduction; shoulder abduction: "
            "elbow_flexion) (default: none, the arm free)"
        ),
    )


def straps(values: list[tuple[str, float | None]]) -> dict[str, float | None] | None:
    """The ``--strap`` options as ``joint_holds`` (None without any); a joint given twice is an error."""
    from rehablfd.errors import ParameterError

    out: dict[str, float | None] = {}
    for name, angle in values:
        if name in out:
            raise ParameterError(f"--strap {name}: given twice")
        out[name] = angle
    if AUTO_STRAPS in out and len(out) > 1:
        raise ParameterError("--strap auto: derives every strap from the exercise; give it alone")
    return out or None


def resolve_straps(
    holds: dict[str, float | None] | None, exercise: Any, limb_length: float
) -> dict[str, float | None] | None:
    """``holds`` with ``--strap auto`` replaced by the straps of the exercise's reference path at
    ``limb_length`` (:func:`rehablfd.experiments.straps.strap_holds`); the others as given."""
    if not holds or AUTO_STRAPS not in holds:
        return holds
    from rehablfd.experiments.straps import strap_holds

    path = exercise.dmp.reference_path(limb_length)
    return strap_holds(path.positions, path.quaternions, limb_length) or None
