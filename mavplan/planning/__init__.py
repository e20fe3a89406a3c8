"""The planning core (Park et al.): pure, arrays in and arrays out, km in the ENU plane.

The data flow: :mod:`.scenario` -> :mod:`.threat_model` (eq. 1) -> :mod:`.survivability`
(eq. 2, 4, as J = -ln S) -> :mod:`.roadmap` (step 1: Voronoi + Dijkstra) -> :mod:`.vvco`
(step 2) or :mod:`.simultaneous` (the SQP baseline) -> :mod:`.prune` -> :mod:`.pipeline`
(:func:`~.pipeline.plan`); :mod:`.options` holds :class:`~.options.PlanOptions`,
:mod:`.report` the paper-style tables. No I/O, no MAVLink: it imports nothing of mavplan but
:mod:`mavplan.errors`.
"""
