"""Hand-written firmware platform sources (copied into every generated sketch)."""
from pathlib import Path

ARDUINO_MEGA_DIR = Path(__file__).resolve().parent / "arduino_mega"
