"""Transition datasets (HDF5): schema, streaming writer, reader with episode-wise splits,
merging of shards, and synthetic systems with known dynamics. See ``docs/datasets.md``."""

from .merge import merge_datasets
from .reader import DatasetSplits, Split, TransitionDataset, open_dataset
from .schema import SCHEMA_VERSION, check_layout
from .writer import TransitionWriter

__all__ = [
    "SCHEMA_VERSION",
    "DatasetSplits",
    "Split",
    "TransitionDataset",
    "TransitionWriter",
    "check_layout",
    "merge_datasets",
    "open_dataset",
]
