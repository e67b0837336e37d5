"""Operator HMI (reaches the PLC only through the gateway)."""
