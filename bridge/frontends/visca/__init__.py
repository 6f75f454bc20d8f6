"""Sony's VISCA over IP (UDP): the 8-byte framing (:mod:`.framing`), the pan-tilt command subset and
its replies (:mod:`.messages`), units and signs (:mod:`.units`), and what each request asks of the rig
(:mod:`.camera`); ``docs/visca.md``."""
