"""Root conftest: import the installed packages first; a pytest-xdist worker's ROS domains.

With --import-mode=importlib pytest would otherwise register the package *folders*
(auv_plant_sim/, auv_depth_control/, which hold package.xml and setup.py) under the package
names and hide the real modules from the tests inside them.
"""

import os

import auv_depth_control  # noqa: F401
import auv_plant_sim  # noqa: F401


def pytest_configure(config):
    """Under pytest-xdist, the worker's own block of ROS domains (test/ros_helpers.py) is its
    ROS_DOMAIN_ID too: whatever starts without an explicit domain stays apart from the other
    workers."""
    import ros_helpers  # test/ is on the path (setup.cfg: pythonpath)
    if ros_helpers.xdist_worker() is not None:
        os.environ['ROS_DOMAIN_ID'] = str(ros_helpers.domain_block_start())
