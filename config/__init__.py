"""Shipped configuration: camera profiles, label sets (YAML). `CONFIG_DIR` locates them."""

from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parent
