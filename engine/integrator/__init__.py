"""The hand-written integrators and what they share.

``rkf45`` (the paper's Runge-Kutta-Fehlberg 4(5) and the step-size controller every explicit
method uses), ``dop853`` (Dormand-Prince 8(5,3)), ``rodas4`` (the L-stable Rosenbrock method),
``bdf`` (variable-order BDF/NDF); ``interpolate`` (dense output between accepted steps and the
crossing times found on it), ``settings`` (the run-settings vector) and ``status`` (the codes a
case ends with).  The ``auto`` switch between DOP853 and BDF lives in the case loop,
``engine.core.run_case``.
"""
