"""Spraying by map: a survey's tree map, looked up at the current GNSS position and
heading, gives the per-section canopy geometry the LiDAR would give (SENSOR mode,
source MAP)."""
