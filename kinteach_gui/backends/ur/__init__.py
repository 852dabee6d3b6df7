"""Universal Robots over RTDE: the driver process, the backend and a loopback controller."""
