"""The laws on a real arm: a device interface, a wire protocol, the twin, the ED-MK4 and a fixed-rate runtime.

``armlaws run --device twin|serial:PORT|mk4:PORT`` (``armlaws.lab.cli.run``) drives them; the
page ``docs/hardware.md`` documents the interface, the protocol byte by byte and the exit
statuses. Each module holds one idea (``device``, ``protocol``, ``twin``, ``runtime``, ...).
"""
