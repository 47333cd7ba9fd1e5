"""The robot: a URDF with its actuation and limits (:class:`~.robot.Robot`), the URDF checks, the catalogue of robots nvc_pin knows, and the state manifold."""
