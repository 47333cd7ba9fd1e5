"""Closed loops: :func:`~.closed_loop.simulate` drives a plant (:mod:`.plants`) by a receding-horizon controller, with measurement noise and actuation delay (:mod:`.sensing`)."""
