"""Label sets: class names, colours, ignore index and the traversability role of each class.

One description for every label set (the product's unified set, CamVid, Vistas, ...), read from
`config/labels/*.yaml`. It lives in `devices/` because recorded and synthetic walks carry labels
and name their set in `walk.yaml`; segmentation, training and evaluation import it from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from config import CONFIG_DIR
from devices.schema import ConfigError, load_yaml, shipped_path, spec

ROLES = ("traversable", "curb", "obstacle", "other", "ignore")


@dataclass(frozen=True, kw_only=True)
class LabelClass:
    # Class index in label images.
    id: int = spec(range=(0, 254))
    # Short lower-case name, e.g. "sidewalk".
    name: str = spec()
    # Display colour, RGB 0-255.
    color: tuple[int, int, int] = spec(range=(0, 255))
    # What the class means for walking: traversable, curb, obstacle, other or ignore.
    role: str = spec(choices=ROLES)


@dataclass(frozen=True, kw_only=True)
class LabelSet:
    # Name of the set, e.g. "assist".
    name: str = spec()
    # What the set is and where it comes from.
    description: str = spec(default="")
    # Label value that is ignored in loss and metrics.
    ignore_index: int = spec(default=255, range=(0, 255))
    classes: tuple[LabelClass, ...] = spec(default=())
    # Optional mapping from another set's names to ours: {other_set: {their_name: our_name}}.
    mappings: dict[str, dict[str, str]] = spec(default={})

    def __post_init__(self) -> None:
        ids = [c.id for c in self.classes]
        if ids != list(range(len(ids))):
            raise ConfigError(
                f"label set '{self.name}': class ids must be 0..N-1 in order, found {ids}"
            )

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.classes]

    def id_of(self, name: str) -> int:
        for c in self.classes:
            if c.name == name:
                return c.id
        raise KeyError(f"label set '{self.name}' has no class '{name}'; classes: {self.names}")

    def palette(self) -> np.ndarray:
        """uint8 256x3 RGB lookup table (ignore and unused ids are black)."""
        lut = np.zeros((256, 3), np.uint8)
        for c in self.classes:
            lut[c.id] = c.color
        return lut

    def role_ids(self, role: str) -> list[int]:
        return [c.id for c in self.classes if c.role == role]

    def lut_from_names(self, source: str, names: list[str]) -> np.ndarray:
        """uint8 256-entry lookup: source class index -> our id, by this set's mapping for
        `source` (unmapped and out-of-range indices -> our ignore index)."""
        if source not in self.mappings:
            raise ConfigError(
                f"label set '{self.name}' has no mapping from '{source}'; known: {sorted(self.mappings)}"
            )
        mapping = self.mappings[source]
        lut = np.full(256, self.ignore_index, np.uint8)
        for k, name in enumerate(names[:256]):
            if name in mapping:
                lut[k] = self.id_of(mapping[name])
        return lut

    def lut_from(self, other: LabelSet) -> np.ndarray:
        """Lookup from another shipped label set's ids to ours (identity for the same set)."""
        if other.name == self.name:
            lut = np.arange(256, dtype=np.uint8)
            lut[len(self.classes) :] = self.ignore_index
            lut[self.ignore_index] = self.ignore_index
            return lut
        return self.lut_from_names(other.name, other.names)

    def colorize(self, labels: np.ndarray) -> np.ndarray:
        """uint8 HxW ids -> uint8 HxWx3 RGB."""
        return self.palette()[labels]


@lru_cache(maxsize=16)
def load_label_set(name_or_path: str = "assist") -> LabelSet:
    """A shipped label set by name (config/labels/NAME.yaml) or a YAML path."""
    return load_yaml(shipped_path(name_or_path, CONFIG_DIR / "labels", "label set"), LabelSet)
