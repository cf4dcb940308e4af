"""Sensors: the body-mounted laser scanner."""
