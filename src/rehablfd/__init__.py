"""rehab-lfd: see, learn, assist.

A physiotherapist's RGB-D demonstration becomes a body-centric Cartesian DMP that a
collaborative robot delivers to a patient at the patient's own pace, inside a virtual
tunnel, under a GMR force-corridor safety supervisor.

Layers (a module imports only from its own layer or below)::

    geometry -> perception, learning -> control -> backends, sim -> runtime -> store, report -> cli
"""

__version__ = "0.1.0"
