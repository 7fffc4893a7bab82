"""Emulated devices, above the hardware layer: the twin (the physical-arm plant behind the wire
protocol on a pseudo-terminal), the ED-MK4 emulator, the pty loop they share and the child process
that runs one. They import ``armlaws.hw`` and the model, never ``armlaws.lab``.
"""
