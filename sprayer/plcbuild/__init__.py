"""`sprayer plc build`: from the one ST source to what each target and the
gateway need — the OpenPLC program file, the S7-1200 SCL sources and
exchange DBs, and the exchange-map file the gateway reads its addresses from."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PLC_DIR = ROOT / "plc"
LIB_FILES = sorted((PLC_DIR / "lib").glob("*.st"))
OPENPLC_MAIN = PLC_DIR / "openplc" / "sprayer_main.st"
SOURCES = [*LIB_FILES, OPENPLC_MAIN]
