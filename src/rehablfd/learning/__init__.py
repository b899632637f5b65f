"""Learning: demonstration → Cartesian DMP → reference path over the phase; force model → corridor.

``trajectory`` (the trajectory CSV), ``dmp`` / ``dmp_core`` (Cartesian DMP, Ijspeert et al. 2013;
Ude et al. 2014), ``reference`` (the phase table the controller samples), ``force_model`` /
``corridor`` (GMM/GMR and the ±kσ lookup table), ``exercise`` (the versioned exercise JSON),
``synthetic`` (demonstrations for tests and benchmarks). See docs/learning.md.
"""
