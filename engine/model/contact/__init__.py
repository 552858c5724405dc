"""Contact between the disk and the annular ring: the geometry and friction, and the normal-force laws.

A normal-force law is one module in this package, and adding one takes that module and its line
in ``registry.LAWS``: ``forces.law_kernels`` compiles the contact's law kernels for it, and the
case loop of a model with that law is built on them (``engine.core.model``).  The module holds:

* ``NAME``: the value of the ``contact_law`` parameter that chooses it;
* ``FIELDS``: its parameters as ``engine.model.field.Field`` s.  They join the parameter vector
  after the rotor's own (``engine.model.params``), are validated against their bounds, and are
  listed in docs/parameters.md, all from this tuple;
* ``MEMORY``: the names of slots it keeps (``()`` for none), at the end of the parameter vector:
  constants it derives from its fields, and what it remembers between steps;
* the kernels, each taking the law's first field index ``base`` and first memory index ``mem``:
  ``prepare(p, base, mem)``, which sets the memory as a case starts;
  ``normal_force(pen, pen_rate, p, base, mem)`` (N, before the ``consistent`` model's clip at 0);
  ``normal_force_partials(pen, pen_rate, p, base, mem)``, its derivatives along pen and pen_rate;
  ``contact_time(m, v, p, base)``, the length of a head-on contact of mass ``m`` at approach
  speed ``v`` (s), which the touch-down guard and the metrics' quadrature scale by; and
  ``touch_down(pen_rate, p, base, mem)`` / ``lift_off(p, base, mem)``, called by the case loop
  after a step that starts or ends a contact, to update the memory;
* ``ENUMS``: its parameters given by name, ``{field: {name: code}}``;
* ``check(params)``: why the case's resolved parameters (a dict) are beyond what the law can
  represent, or None; ``engine.cases.resolve_params`` refuses the case with that message;
* ``linear_coefficients(P, base)``: per row of a parameter block, the stiffness and damping
  (K, C) of the law where it is the linear F_n = K p + C p', NaN where it is not; the
  closed-form predictions (``engine.metrics.predict``) are for that linear law.
"""
