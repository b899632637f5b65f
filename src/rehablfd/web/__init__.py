"""The clinic's web app (``rehab serve``): upload, review and approve a demonstration, manage
patients and their exercises, run and watch simulated sessions, follow a patient's progress.

Above :mod:`rehablfd.store`, :mod:`rehablfd.analysis` and :mod:`rehablfd.report`, beside
:mod:`rehablfd.cli` in the layering: it calls the library (perception, learning, the simulated
session, the session store, the report) and re-implements none of it. docs/web.md describes it.
"""
