"""The stators the disk can strike: a ring that stays put, or one that moves on its support.

A stator is one module in this package (or in a plugin, below), as a contact law is one module of
``engine.model.contact``; the ``ring`` parameter chooses it by its ``NAME`` (``ring = "none"``, a
free rotor, is no stator at all: the fixed ring's loop with the contact off).  Its case loop is
compiled with its kernels the first time a case uses it (``engine.core.model``).  The module holds:

* ``NAME``: the value of the ``ring`` parameter that chooses it, and ``DESCRIPTION``, what the
  parameter table says of it;
* ``FIELDS``: its parameters as ``engine.model.field.Field`` s.  They join the parameter vector
  after the rotor's own and before the contact laws' (``engine.model.params``: the stator at ring
  code c starts at ``STATOR_BASES[c]``), are validated against their bounds, are ignored (and
  refused when given) by a case of another stator, and are listed in the parameter table;
* ``STATE``: ``(name, meaning)`` of the states it adds after the rotor's 8, its coordinates and
  then their rates in the same order (a recorded trajectory's columns carry the names).  The rotor's
  first 8 are then the disk's state *relative to the stator*, so the contact, its law and every
  metric read them as they do against a fixed ring;
* ``CENTRE``: the names of its centre's x and y among ``STATE``, its first two coordinates (the case
  loop's metrics read them there; the registry refuses others), or ``()`` for a stator that does not
  move.  The ``ring_*`` metrics are of its centre, and its whirl is the stator's term of the
  frequency range: where the centre's mean displacement is over 2 % of the gap, a window's
  ``range_freq_hz`` is at least its |whirl| (``engine.metrics.classify.range_frequency_hz``);
* ``LANDS``: whether an integrator may land on the contact's events (DOP853's landing is written
  for a stator that does not move);
* ``JACOBIAN_WORK_SHAPE``: the scratch its Jacobian needs (None: the rotor's);
* ``kernels(base, rotor)``: the rotor model's kernels it replaces, each mapped to its own, compiled
  for its fields at ``base`` in the parameter vector: ``rhs`` and ``jacobian`` (of its whole state)
  and ``impact_mass`` (the mass a head-on impact moves, which the contact's time scale is taken
  of).  ``rotor`` is ``engine.model.rhs.ROTOR_KERNELS``, the rotor's kernels by name, given by the
  case loop's builder: a stator imports none of them, since they read the parameter layout its
  own fields are part of.  ``engine._jit.rebind`` carries its kernels into every kernel that
  reaches the rotor's;
* ``LIMITS``: what bounds the model of it, each ``(reason, metric, field)``: a row whose run's
  metric (``engine.metrics.online``) exceeds that field of its own is invalid, ``invalid_reason``
  the reason (``engine.metrics.classify``);
* ``PREDICTED``, ``predictions(P, base, omega, contact)`` and ``DEVIATIONS``: its closed forms, the
  ``pred_*`` columns as ``(name, unit, meaning)``, their values for a block of its own rows (``omega``
  the set spin in rad/s, NaN for a run-up; ``contact`` the rows' ``engine.metrics.predict.ContactTerms``),
  and its ``dev_*`` columns as ``(name, unit, meaning, metric, predicted column, regime)``
  (``engine.metrics.predict``).  The rotor's own fields are read from ``engine.model.rotor``.

The registry (``registry.check_stator``) refuses a module that lacks one of these.

A stator outside this package registers itself under the entry-point group ``rubmap.stators``
(``[project.entry-points."rubmap.stators"]`` in its distribution's ``pyproject.toml``, the value
its module): it gets the next ring code after the built-in ones, its fields join the parameter
vector, and its source keys the compiled-code cache with the engine's own.
"""
