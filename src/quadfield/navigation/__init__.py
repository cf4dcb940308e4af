"""Navigation: the artificial potential field."""

from quadfield.navigation.potential import FieldGains, field_command, khatib_magnitude, repulsion

__all__ = ["FieldGains", "field_command", "khatib_magnitude", "repulsion"]
