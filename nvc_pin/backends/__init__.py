"""Backends of the hot loops: compiled sweeps (:mod:`.native`) and the generated step (:mod:`.generated`); each falls back to the Python path when it cannot build."""
