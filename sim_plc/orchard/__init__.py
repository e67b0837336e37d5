"""Simulated orchard: tree rows, a ray-cast 2D LiDAR serving SCIP 2.0, GNSS track, logs, ground truth."""
from sim_plc.orchard.run import RunConfig, RunPaths, simulate_run, simulate_scans

__all__ = ["RunConfig", "RunPaths", "simulate_run", "simulate_scans"]
