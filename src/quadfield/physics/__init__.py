"""Independent physics engines as plants (MuJoCo, design §5.3)."""
