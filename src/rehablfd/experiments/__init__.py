"""Simulated sessions, calibration and the paper's eight experiments (§IV) in simulation.

* :func:`rehablfd.experiments.session.simulate_session` — one exercise on the MuJoCo UR5e with a
  simulated patient and a named scenario (:mod:`rehablfd.experiments.scenarios`);
* :func:`rehablfd.experiments.calibration.calibrate` — the patient's GMR force model;
* :func:`rehablfd.experiments.suite.run_experiments` — the eight experiments, numbers and figures.

docs/experiments.md documents every number these produce.
"""
