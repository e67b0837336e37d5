"""The operator's words for the PLC's alarm bits and the gateway's own alarms, as the farm shows
them (the HMI has the same table in hmi/static/hmi.js; a test keeps the two equal). An alarm
this table does not know is shown by its name."""
from __future__ import annotations

ALARM_TEXT = {
    "ALM_ESTOP": "EMERGENCY STOP",
    "ALM_PRESSURE_LOW": "Pressure too low: spraying stopped",
    "ALM_PRESSURE_SENSOR": "Pressure transmitter fault",
    "ALM_FLOW_SENSOR": "Flowmeter fault",
    "ALM_GATEWAY_STALE": "Gateway section data (LiDAR or map) stale: following the optical sensors",
    "ALM_SETPOINT_CLAMPED": "LiDAR canopy cross-section out of range (limited)",
    "ALM_QUEUE_OVERFLOW": "Look-ahead queue overflow",
    "ALM_OPTICAL_LEFT": "Optical sensor LEFT fault",
    "ALM_OPTICAL_RIGHT": "Optical sensor RIGHT fault",
    "ALM_HEIGHT_LEFT": "Height sensor LEFT fault",
    "ALM_HEIGHT_RIGHT": "Height sensor RIGHT fault",
    "ALM_BAD_COMMAND": "PLC refused a command",
    "ALM_LEAD_LIMITED": "Delay compensation limited",
    "ALM_SPEED_INVALID": "Speed reading invalid",
    "ALM_DOSE_SHORT": "Dose cannot be held at this speed and pressure: slow down",
    "ALM_TRIM_LIMIT": "Flowmeter trim at its limit: check the nozzles, the filter and the flowmeter",
    "GW_NOT_FINITE": "PLC holds a value that is not a number",
    "GW_BUILD_MISMATCH": "PLC runs another program version: nothing is written (deploy this build)",
}


def alarm_text(name: str) -> str:
    return ALARM_TEXT.get(name, name)
