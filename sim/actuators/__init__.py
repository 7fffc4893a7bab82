"""Actuator models of the plant's joints (``registry.ACTUATORS``); none by default: ideal torque sources."""
