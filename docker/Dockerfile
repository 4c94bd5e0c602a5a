# syntax=docker/dockerfile:1
# ROS 2 Jazzy image of the project: Ubuntu 24.04 (Python 3.12) with the official ROS apt packages,
# the project installed by `make install` -- the very step CI runs (.ci/run -> make test -> make
# install: .venv + requirements.lock + pip -e of every package) -- and the colcon workspace
# ros2_ws/ built over it. Build from the repository root:
#   docker build -f docker/Dockerfile -t ilc-topt:jazzy .
FROM ros:jazzy-ros-base

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg \
    ILC_HOME=/opt/ilc

# make and venv for `make install`, cmake and g++ for its build of the interface package
# (rosidl; the BUILD_DEBS of the Makefile); EGL/GL (Mesa, or OSMesa) for MuJoCo's offscreen
# rendering of the report video (the GL_DEBS of the Makefile).
RUN apt-get update \
 && apt-get install -y --no-install-recommends make python3-venv cmake g++ libegl1 libgl1 \
    libegl-mesa0 libgl1-mesa-dri libosmesa6 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/ilc

# Install inputs first so that editing tests or docs does not reinstall the dependencies.
COPY Makefile pyproject.toml requirements.in requirements.lock ./
COPY packages/ packages/
RUN --mount=type=cache,target=/root/.cache/pip make install

# The colcon workspace (ros2_ws/src links to ../../packages/<pkg>), built with the venv's colcon
# exactly as README and tests/test_colcon_workspace.py do (ROS 2 and its cmake modules from the
# venv, named by AMENT_PREFIX_PATH).
COPY ros2_ws/ ros2_ws/
RUN cd ros2_ws && AMENT_PREFIX_PATH=/opt/ilc/.venv ../.venv/bin/colcon build --event-handlers console_direct- desktop_notification-

# CI entry point and tests, so that `docker run --rm ilc-topt:jazzy bash .ci/run` runs CI here.
COPY .ci/ .ci/
COPY tests/ tests/
COPY docs/ docs/

COPY docker/entrypoint.sh /usr/local/bin/ilc-entrypoint
ENTRYPOINT ["/usr/local/bin/ilc-entrypoint"]
CMD ["bash"]
