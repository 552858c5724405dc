"""The hand-written integrators and what they share.

``rkf45`` (the paper's Runge-Kutta-Fehlberg 4(5)), ``dop853`` (Dormand-Prince 8(5,3)), ``rodas4``
(the L-stable Rosenbrock method), ``bdf`` (variable-order BDF/NDF); ``explicit`` (any explicit
embedded Runge-Kutta method from its tableau), ``control`` (the error norm, the step-size
controller, the smallest step and the automatic first step every method shares), ``interpolate``
(dense output between accepted steps and the crossing times found on it), ``settings`` (the
run-settings vector) and ``status`` (the codes a case ends with).  ``auto`` is a policy over DOP853
and BDF.  Every method offers the case loop (``engine.core``) the same kernels, ``protocol``'s; a new
method is its module and its name in ``settings._BUILT_IN``, or a module of another distribution
under the entry-point group ``rubmap.integrators``.
"""
