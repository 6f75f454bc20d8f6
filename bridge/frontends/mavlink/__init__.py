"""MAVLink Gimbal Protocol v2 (pymavlink's generated dialect is the codec): connection URLs
(:mod:`.url`), the FRD frame (:mod:`.frames`), the messages the rig sends (:mod:`.messages`) and the
gimbal manager's state machine (:mod:`.manager`); ``docs/mavlink.md``."""
