"""Files: the HDF5 helpers every format shares, atomic writes and provenance."""
