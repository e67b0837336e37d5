"""The `sprayer` command: the only code that knows every part of the system."""
