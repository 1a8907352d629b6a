"""ament_python packaging of the Vortex autonomy stack (also pip-installable for development)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "vortex_autonomy"
VERSION = "0.1.0"  # keep equal to <version> in package.xml (test_packaging checks it)

# What the robot's nodes import (rclpy and the ROS message packages come from ROS 2 Jazzy,
# apt on the robot, the ros-jazzy-* wheels of requirements.txt here). The versions are pinned
# in requirements.txt; package.xml names the same as exec_depend (test_packaging checks both).
ROBOT_REQUIRES = ["numpy", "scipy", "PyYAML", "transitions", "mcap", "mcap-ros2-support"]
EXTRAS = {
    # the SIL and the tools of vortex_sim: figures, the studies' progress and cluster, the
    # live view (package.xml: test_depend, so that a robot's rosdep leaves them out)
    "sil": ["matplotlib", "tqdm", "dask", "distributed", "foxglove-sdk"],
    "test": ["pytest", "pytest-xdist", "rosbags", "ruff"],
}

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    package_data={p: ["py.typed"] for p in
                  ["vortex_guidance", "vortex_control", "vortex_supervisor", "vortex_sim",
                   "vortex_msgs_py", "vortex_common"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/missions", glob("config/missions/*.yaml")),
        (f"share/{PACKAGE}/config/worlds", glob("config/worlds/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools", *ROBOT_REQUIRES],
    extras_require=EXTRAS,
    zip_safe=True,
    maintainer="Vortex NTNU",
    maintainer_email="software@vortexntnu.no",
    description="Stepwise C3 path generation, maneuvering guidance and backstepping control "
                "for the Manta AUV",
    license="MIT",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "vortex-path = vortex_guidance.cli:path_main",
            "vortex-allocate = vortex_control.cli:allocate_main",
            "vortex-closed-loop = vortex_sim.cli:closed_loop_main",
            # nodes of the graph (vortex_msgs_py/graph.py lists them)
            "vortex-recorder = vortex_sim.recorder_node:main",
            "vortex-waypoint-source = vortex_sim.waypoint_source_node:main",
            "vortex-mission-manager = vortex_supervisor.mission_manager_node:main",
            "vortex-risk-manager = vortex_supervisor.risk_manager_node:main",
            "vortex-control-mode-manager = vortex_supervisor.control_mode_manager_node:main",
            "vortex-path-generator = vortex_guidance.path_generator_node:main",
            "vortex-guidance = vortex_guidance.guidance_node:main",
            "vortex-controller = vortex_control.controller_node:main",
            "vortex-thrust-allocator = vortex_control.thrust_allocator_node:main",
            "vortex-thruster-interface = vortex_control.thruster_interface_node:main",
            "vortex-simulator = vortex_sim.simulator_node:main",
            "vortex-perception = vortex_sim.perception_node:main",
            # tools
            "vortex-sil = vortex_sim.sil_entry:main",
            "vortex-replay = vortex_sim.replay:main",
            "vortex-bag = vortex_sim.bagtool:main",
            "vortex-world = vortex_sim.world_cli:main",
            "vortex-study = vortex_sim.study:main",
            "vortex-preflight = vortex_supervisor.preflight_cli:main",
            "vortex-foxglove = vortex_sim.foxglove_node:main",
        ],
    },
)
