"""Open any recorded scan log by what it is: a ROS 1 .bag, a ROS 2 bag folder, an NPZ or text log, or a run folder."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from gateway.lidar.plainlog import TEXT_MAGIC, LogError, read_npz, read_text
from gateway.lidar.rosbag import is_ros1_bag, read_bag
from gateway.lidar.scan import ScanLog


def open_log(path: str | Path, progress: Callable[[int], object] | None = None) -> ScanLog:
    """Read a whole log. A folder is a bag (metadata.yaml) or a simulated run (scans.npz, else bag/)."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file or folder")
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            return read_bag(path, progress=progress)
        if (path / "scans.npz").exists():
            return read_npz(path / "scans.npz")
        if (path / "scans.txt").exists():
            return read_text(path / "scans.txt")
        if (path / "bag" / "metadata.yaml").exists():
            return read_bag(path / "bag", progress=progress)
        raise LogError(f"{path}: folder holds no ROS 2 bag (metadata.yaml) nor scans.npz / scans.txt")
    if path.suffix == ".npz":
        return read_npz(path)
    if is_ros1_bag(path):
        return read_bag(path, progress=progress)
    with path.open("rb") as f:
        head = f.read(len(TEXT_MAGIC))
    if head == TEXT_MAGIC.encode():
        return read_text(path)
    raise LogError(f"{path}: not a scan log (neither NPZ, nor text starting {TEXT_MAGIC!r}, nor a ROS 1 .bag "
                   "nor a ROS 2 bag folder)")
