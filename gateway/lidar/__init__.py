"""LiDAR scan sources: the Hokuyo UST-10LX over SCIP 2.0, ROS 2 bags, the plain NPZ / text logs."""
