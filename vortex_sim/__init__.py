"""6-DOF vehicle model (thesis ch. 4) and the in-process closed loop for tests and studies."""
