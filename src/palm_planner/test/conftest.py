"""Puts this folder on sys.path so the tests share `part_strategies` (pytest runs with
--import-mode=importlib, which does not do that)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
