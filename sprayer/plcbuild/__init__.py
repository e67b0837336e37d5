"""`sprayer plc build`: from the one ST source to what each target and the
gateway need — the OpenPLC program file, the S7-1200 SCL sources and
exchange DBs, and the exchange-map file the gateway reads its addresses from."""
from __future__ import annotations

from sim_plc.program import REPO as ROOT
from sim_plc.program import sprayer_sources

SOURCES = sprayer_sources()

__all__ = ["ROOT", "SOURCES"]
