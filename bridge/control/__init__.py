"""The pure control step: events in, a target and a speed-limited command out.

No I/O, no clock, no logging. :func:`bridge.control.step.step` is the whole control law of one tick,
``step(state, events, now, params) -> (state, command)``; the daemon loop (``bridge.daemon``) feeds it
input reports, control messages and servo readings, and writes ``command.goals`` to the bus.

- :mod:`~bridge.control.kinematics`: joint angles <-> orientation, projection onto the reachable set.
- :mod:`~bridge.control.follower`: joint-space motion under a speed and an acceleration bound.
- :mod:`~bridge.control.mappings`: arcball, trackball, rate and euler mappings of the virtual cursor.
- :mod:`~bridge.control.params`: the step's parameters, derived once from the config.
- :mod:`~bridge.control.events`: what the step consumes.
"""
