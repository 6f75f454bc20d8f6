"""The servo bus: Dynamixel servos on dynamixel-sdk, their units and rig setup, and a simulated twin.

:mod:`bridge.servo.interface` is what the daemon uses (:class:`~bridge.servo.interface.ServoBus`);
:mod:`bridge.servo.bus` is it on real servos (:class:`~bridge.servo.bus.DxlBus`), and
:mod:`bridge.servo.fake` its in-process twin for fake-clock tests. Only the device modules of this
package (:mod:`~bridge.servo.port`, :mod:`~bridge.servo.link`) speak the SDK's camelCase; the codec
(:mod:`~bridge.servo.protocol2`), the units (:mod:`~bridge.servo.units`, the one place ticks exist) and
the control tables (:mod:`~bridge.servo.control_table`) are pure. See docs/servo-bus.md.
"""
