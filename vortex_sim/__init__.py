"""Not on the robot: the simulated plant (thesis eq. 4.9, on vortex_common.model's kinematics),
the SIL's nodes (simulator, perception emulator, waypoint source, recorder) and launcher, the
in-process closed and mission loops, studies, figures and bag tools. Nothing of the robot's
packages imports it; its libraries are the "sil" extra."""
