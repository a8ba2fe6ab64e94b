"""Demonstrations: the on-disk dataset, the synthetic human-like demonstrator, video capture."""

from paperwrap.demos.dataset import (
    PHASES,
    SCHEMA_VERSION,
    DatasetError,
    Demo,
    load_dataset,
    save_dataset,
)

__all__ = ["PHASES", "SCHEMA_VERSION", "DatasetError", "Demo", "load_dataset", "save_dataset"]
