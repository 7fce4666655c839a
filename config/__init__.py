"""Shipped configuration: camera profiles, label sets (YAML). `CONFIG_DIR` locates them."""

from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parent

#: The walk `assist run` replays when given no camera: committed, synthetic, with ground truth.
SAMPLE_WALK = CONFIG_DIR / "walks" / "sample"
