"""bridge: a HID trackball to Dynamixel pan-tilt gimbal bridge."""

__version__ = "0.1.0"
