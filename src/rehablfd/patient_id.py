"""The pseudonymous patient id: one check wherever an id is taken (the CLI's ``--patient``, the
session store, calibration and registration files), so that no record is bound to a blank id."""

from __future__ import annotations

from rehablfd.errors import ParameterError

MAX_LENGTH = 64
"""Longest id [characters]: a pseudonym, not a name."""


def check_patient_id(value: object, what: str = "patient id") -> str:
    """``value`` if it is a pseudonymous id: a string of 1..:data:`MAX_LENGTH` printable
    characters, not blank, without leading or trailing spaces.

    Raises:
        ParameterError: what is wrong with it, and the value.
    """
    if not isinstance(value, str) or not value.strip():
        raise ParameterError(f"{what}: expected a pseudonymous patient id, got {value!r}")
    if value != value.strip():
        raise ParameterError(f"{what}: {value!r} has leading or trailing spaces")
    if len(value) > MAX_LENGTH or not value.isprintable():
        raise ParameterError(
            f"{what}: expected 1-{MAX_LENGTH} printable characters (a pseudonym, not a name), "
            f"got {value!r}"
        )
    return value
