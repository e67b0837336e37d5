"""Soft PLC: ST front end, scan-cycle runtime, Modbus/S7 servers; plant models and lab protocol."""
