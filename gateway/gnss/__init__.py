"""GNSS input: NMEA 0183 parsing and validation, fix records, serial and log sources."""
