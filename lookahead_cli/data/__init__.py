"""Transition datasets (HDF5): writer, reader, schema."""
