"""The farm server's JSON API and its one page with the map (static/), behind the HMI's login."""
from pathlib import Path

STATIC_DIR = Path(__file__).with_name("static")
