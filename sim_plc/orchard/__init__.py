"""Simulated orchard: tree rows, a ray-cast 2D LiDAR serving SCIP 2.0, GNSS track, logs, ground truth."""
