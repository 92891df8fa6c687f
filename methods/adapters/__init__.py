"""Adapters between ikbench problems and the IK libraries the peer methods call: the robot
as each library loads it (a MuJoCo model, a serial chain's URDF, a Robotics Toolbox ETS) and
the common base of the Toolbox's solvers. They build on :mod:`ikbench.methods.framework` and
import no method."""
