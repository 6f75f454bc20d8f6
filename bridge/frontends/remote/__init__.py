"""Remote operation over Zenoh: the trackball on one machine, gimbals on others (``docs/remote.md``).

- :mod:`bridge.frontends.remote.protocol`: the versioned JSON payloads and key expressions (pure);
- :mod:`bridge.frontends.remote.tracker`: one operator's input stream -> control events (pure);
- :mod:`bridge.frontends.remote.session`: the Zenoh session from ``[remote]`` and the command line;
- :mod:`bridge.frontends.remote.gimbal`: a daemon served on its key (input, ctl, state, telemetry);
- :mod:`bridge.frontends.remote.operator`: the local trackball published to gimbals, their telemetry watched;
- :mod:`bridge.frontends.remote.ctl`: control messages and telemetry of remote rigs (``bridge ctl --remote``).

Zenoh is imported only inside these modules' functions (it is the optional extra ``remote``), so importing
this package never needs it.
"""
