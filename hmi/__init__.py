"""Operator HMI (reaches the PLC only through the gateway): static pages that the
gateway service serves from STATIC_DIR and that poll its JSON API."""
from pathlib import Path

STATIC_DIR = Path(__file__).with_name("static")
