"""Backends of the hot loops: compiled sweeps (:mod:`.native`) and the generated step (:mod:`.generated`).

:mod:`.choice` is the ``backend`` keyword by which each object picks one: ``"auto"`` falls back to the
Python path where a module cannot build, ``"python"`` is that path, ``"compiled"`` raises instead of
falling back.
"""
