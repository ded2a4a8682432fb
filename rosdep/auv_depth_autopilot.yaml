# rosdep keys for the pure-Python libraries that the packages use from PyPI (not packaged for
# Ubuntu 24.04). rosdistro's rosdep database may or may not define them (it could not be
# checked from the development machines); this file defines them so that `rosdep install`
# resolves every key either way. Register it once, then update:
#
#   echo "yaml file://$PWD/rosdep/auv_depth_autopilot.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-auv-depth-autopilot.list
#   rosdep update
#   rosdep install --from-paths auv_interfaces auv_depth_control auv_plant_sim -y --ignore-src
#
# Versions: requirements.txt pins the ones the project is tested with.
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
