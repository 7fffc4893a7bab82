"""Registers the commands beyond ``simulate`` with the CLI (one import per command module)."""
