"""The ways in from outside: each front end is an adapter on the daemon's command layer
(:mod:`bridge.daemon.commands`): the control socket, the web console, remote operation over Zenoh, and
the protocol servers (VISCA, rotctld, MAVLink)."""
