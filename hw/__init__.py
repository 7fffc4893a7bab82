"""The hardware layer: what drives a real arm, with no experiment code (a user can drive an arm
without the lab).

- ``device``: the ``Device`` lifecycle (as ros2_control's: unconfigured, inactive, active,
  finalized, error), ``Sample``, ``Command``, ``DeviceError``;
- ``kinds``: the command kinds (torque, voltage, position), each with its unit, wire code, safe
  action and controller-side command;
- ``devices``: the device kinds (``twin``, ``serial``, ``mk4``) by name;
- ``protocol``: the framed binary wire protocol (docs/hardware.md);
- ``serial_device``, ``mk4``: the drivers;
- ``supervisor``: the safety checks between the controller stack and the device;
- ``runtime``: the fixed-rate loop that steps the controller stack (``armlaws.ctrl.stack``);
- ``calibration``: joint zero, direction and counts per radian;
- ``realtime``: a line's byte times, sleep-then-spin, ``SCHED_FIFO``.

It imports ``core``, the model (``sim``) and ``ctrl``; the emulators (``armlaws.emu``) sit above it
and ``armlaws.lab`` wires experiments to both.
"""
