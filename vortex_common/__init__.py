"""What every package shares and that is neither control nor ROS: the vehicle's ch. 4 equations
(`model`), the angle wrap (`angles`), the control modes (`control_modes`), the camera zones
(`cameras`), finding and checking the configuration files (`config`), and the console tools'
argument parsing and one-line errors (`cliutil`)."""
