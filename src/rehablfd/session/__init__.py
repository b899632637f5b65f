"""One session core for the robot and the simulation.

* :mod:`~rehablfd.session.files` — the exercise, calibration and registration files, checked
* :mod:`~rehablfd.session.plan` — controller parameters, corridor, path, limits, start placement
* :mod:`~rehablfd.session.dialogue` — what the operator is asked and told (a simulation asks nothing)
* :mod:`~rehablfd.session.rest` — zeroing at rest and the drift check between repetitions
* :mod:`~rehablfd.session.run` — the flow: plan → backend → runtime loop per repetition → results
* :mod:`~rehablfd.session.watch` — a simulated session under the trunk watch

The robot (``rehab run``) and the simulation (``rehab simulate``,
:func:`rehablfd.experiments.session.simulate_session`) build their plan with the same functions
and run it through :func:`~rehablfd.session.run.run_repetitions`; they differ in the backend they
are handed (:func:`rehablfd.backends.factory.make_backend`) and in the dialogue.
"""
