"""hamlib's NET rotator protocol (rotctld over TCP): the command reader and answers
(:mod:`.protocol`) and the rig as a rotator (:mod:`.rotator`); ``docs/rotctld.md``."""
