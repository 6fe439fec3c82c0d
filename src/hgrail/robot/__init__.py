"""The real UR5e cell: robot file, ur_rtde link with its safety layer, marker perception, and the
loopback simulator that lets the whole path run on a machine with no robot (docs/real-robot.md)."""
