"""Command interfaces: what the controller sends to the arm (``registry.COMMAND_KINDS``).

A command interface has two halves: the controller's, here, which turns the law's torque of
eq. (10) (or its u_c) into the command (a torque, a voltage, a position set-point), and the
plant's, in ``armlaws.sim.actuators``, which takes that command (the motors driven by a voltage,
the arm's own position servo).
"""
