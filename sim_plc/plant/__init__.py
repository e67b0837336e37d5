"""The world around the soft PLC for the lab protocol: the sprayer, its targets, valves and pipes."""
from sim_plc.plant.course import Course, Target, orchard_row, paper_course, validate_course
from sim_plc.plant.params import ParamError, PlantParams
from sim_plc.plant.sprayer import PlantInputs, SprayerPlant

__all__ = ["Course", "Target", "orchard_row", "paper_course", "validate_course",
           "ParamError", "PlantParams", "PlantInputs", "SprayerPlant"]
