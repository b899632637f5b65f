"""Argument types shared by the subcommands: bad numbers are usage errors (exit 2) that name the
option and the value, before any work is done or any file is written."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T", int, float)


def _checked(parse: Callable[[str], T], ok: Callable[[T], bool], expected: str, doc: str) -> Callable[[str], T]:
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


seed = _checked(int, lambda v: v >= 0, "an integer >= 0",
                "A random seed: an integer >= 0 (numpy refuses negative seeds).")
positive_int = _checked(int, lambda v: v >= 1, "an integer >= 1", "An integer >= 1.")
positive_float = _checked(float, lambda v: math.isfinite(v) and v > 0.0, "a finite number > 0",
                          "A finite number > 0.")
nonnegative_float = _checked(float, lambda v: math.isfinite(v) and v >= 0.0, "a finite number >= 0",
                             "A finite number >= 0.")
finite_float = _checked(float, math.isfinite, "a finite number", "Any finite number.")
fraction = _checked(float, lambda v: math.isfinite(v) and 0.0 < v <= 1.0, "a number in (0, 1]",
                    "A factor in (0, 1].")


def make_out_dir(path: Path, option: str = "--out") -> None:
    """Create the output directory now, before any work, so that a path that cannot be one (an
    existing file, a file on the way, no permission) fails at once, not after a session's run."""
    from rehablfd.errors import InputFileError

    if path.exists() and not path.is_dir():
        raise InputFileError(f"{option} {path}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(f"{option} {path}: cannot create the output directory ({exc.strerror})") from None


def check_out_file(path: Path, option: str = "--out") -> None:
    """Fail now, before any work, when ``path`` cannot be the file to write: it is a directory, or
    its folder cannot be created (a file on the way, no permission)."""
    from rehablfd.errors import InputFileError

    if path.is_dir():
        raise InputFileError(f"{option} {path}: is a directory, expected a file name")
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise InputFileError(f"{option} {path}: {parent} is not a directory")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(f"{option} {path}: cannot create the folder {parent} ({exc.strerror})") from None


def path(text: str) -> Path:
    """A path that is not empty (``Path("")`` would silently be the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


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
    relaxed arm settles at the start."""
    from rehablfd.sim.patient import DEFAULT_JOINTS

    name, sep, value = text.partition("=")
    name = name.strip()
    ranges = {j.name: j.rom_deg for j in DEFAULT_JOINTS}
    if name not in ranges:
        raise argparse.ArgumentTypeError(f"unknown joint {name!r}, expected one of {', '.join(ranges)}")
    if not sep:
        return name, None
    try:
        angle = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected an angle [deg], got {value!r}") from None
    lo, hi = ranges[name]
    if not (math.isfinite(angle) and lo <= angle <= hi):
        raise argparse.ArgumentTypeError(f"{name}: {value} deg is outside its range of motion {lo:g}..{hi:g} deg")
    return name, angle


def add_strap_option(p: argparse.ArgumentParser) -> None:
    """``--strap JOINT[=DEG]`` (repeatable; :func:`strap`, :func:`straps`), the joints named from
    the simulated patient's model."""
    from rehablfd.sim.patient import JOINT_NAMES

    p.add_argument("--strap", type=strap, action="append", default=[], metavar="JOINT[=DEG]", help=(
        "strap a joint not involved in the exercise (repeatable): JOINT=DEG at that angle, JOINT alone where the "
        f"relaxed arm settles; joints: {', '.join(JOINT_NAMES)}. The paper's protocol (as in rehab experiments): "
        "elbow flexion --strap shoulder_abduction --strap shoulder_flexion; shoulder rotation --strap "
        "shoulder_abduction; shoulder abduction --strap elbow_flexion (default: none, the arm free)"))


def straps(values: list[tuple[str, float | None]]) -> dict[str, float | None] | None:
    """The ``--strap`` options as ``joint_holds`` (None without any); a joint given twice is an error."""
    from rehablfd.errors import ParameterError

    out: dict[str, float | None] = {}
    for name, angle in values:
        if name in out:
            raise ParameterError(f"--strap {name}: given twice")
        out[name] = angle
    return out or None
