"""Run the bad-input corpus (``CORPUS`` of tests/reliability/test_bad_inputs.py) against the rehablfd
on PYTHONPATH and count how each row ends: refused (exit 1/2, the last stderr line ``rehab CMD:
error: ...``, no traceback), accepted (exit 0), traceback; and how many rows meet all their
expectations (exit code, message regex, inputs and database unchanged, nothing written).

    PYTHONPATH=src python scripts/measure_bad_inputs.py tests/reliability/test_bad_inputs.py
    PYTHONPATH=<checkout of abb9d11>/src python scripts/measure_bad_inputs.py tests/reliability/test_bad_inputs.py

docs/reliability.md ("Bad inputs") gives the counts.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import re
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any


class _TmpFactory:
    def mktemp(self, name: str) -> Path:
        return Path(tempfile.mkdtemp(prefix=name))


def _fixture(f: Any, *args: Any) -> Any:
    return f._get_wrapped_function()(*args)  # the function under pytest's fixture decorator


def main(test_file: str) -> None:
    spec = importlib.util.spec_from_file_location("bad_inputs_corpus", test_file)
    assert spec is not None and spec.loader is not None
    m = importlib.util.module_from_spec(spec)
    sys.modules["bad_inputs_corpus"] = m
    spec.loader.exec_module(m)
    files = _fixture(m.files, _TmpFactory())
    db = _fixture(m.db, files)
    base = _fixture(m.corpus_files, files, db, _fixture(m.calibration, files))
    counts = {"refused": 0, "accepted": 0, "traceback": 0, "other": 0, "all expectations": 0}
    for case in m.CORPUS:
        d = Path(tempfile.mkdtemp(prefix="case"))
        if case.make is not None:
            case.make(d, base)
        out = d / "out"
        values = {
            "ex": base["exercise"],
            "demo": base["demo"],
            "cal": base["calibration"],
            "db": db,
            "in": d / "input",
            "out": out,
        }
        argv = [a.format(**values) for a in case.argv]
        db_before, inputs = m._db_content(db), m._digest(d, out)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc: int | str = m.main(argv)
            except SystemExit as exc:
                rc = int(exc.code or 0)
            except Exception:  # noqa: BLE001  (a traceback is what is counted)
                rc = "exception"
                traceback.print_exc()
        text = err.getvalue()
        lines = text.strip().splitlines()
        last = lines[-1] if lines else ""
        if rc == "exception" or "Traceback" in text:
            kind = "traceback"
        elif rc == 0:
            kind = "accepted"
        elif last.startswith(f"rehab {argv[0]}: error: "):
            kind = "refused"
        else:
            kind = "other"
        met = (
            rc == case.code
            and kind == "refused"
            and re.search(case.message, last) is not None
            and m._db_content(db) == db_before
            and m._digest(d, out) == inputs
            and (not out.exists() or (out.is_dir() and not any(out.iterdir())))
        )
        counts[kind] += 1
        counts["all expectations"] += met
        print(f"{case.id:46s} {kind:9s} exit {rc!s:9s} {'ok ' if met else 'NOT'} | {last[:160]}")
    print(f"{len(m.CORPUS)} rows: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main(sys.argv[1])
