"""The ``nvc-pin`` command line (:func:`~.main.main`)."""
