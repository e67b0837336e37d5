"""Python gateway: LiDAR and GNSS drivers, canopy pipeline, maps, savings, PLC link, logbook."""
