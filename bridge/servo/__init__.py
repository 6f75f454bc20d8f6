"""The servo bus: Dynamixel servos on dynamixel-sdk, their units and rig setup, and a simulated twin.

:mod:`bridge.servo.interface` is what the daemon uses (:class:`~bridge.servo.interface.ServoBus`);
:mod:`bridge.servo.fake` is its in-process twin for fake-clock tests. Only the device modules of this
package speak the SDK's camelCase.
"""
