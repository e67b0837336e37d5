"""Canopy sensing (seed 000): scans -> left/right planes -> tree boundaries -> section volumes."""
