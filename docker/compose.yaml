# The ILC system as four containers -- simulator, learner, planner, recorder -- on one bridge
# network, each a separate DDS participant discovered over the network (SUBNET range, multicast
# inside the bridge only). The recorder writes MCAP files to the named volume `mcap`.
#
#   docker compose -f docker/compose.yaml up --build          # ur5e_payload scenario
#   SCENARIO=planar2_payload docker compose -f docker/compose.yaml up
#   docker compose -f docker/compose.yaml run --rm ros2cli ros2 topic list
#
# The node commands are what `ros2 run <pkg> <exe>` resolves to: install/<pkg>/lib/<pkg>/<exe>.
name: ilc-topt

x-node: &node
  image: ilc-topt:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  init: true                  # forwards signals; the nodes stop cleanly on SIGINT
  stop_signal: SIGINT
  stop_grace_period: 30s      # the recorder closes its MCAP file
  networks: [ros]
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4   # no shared memory between containers
    ROS_LOG_DIR: /tmp/roslog
    MPLBACKEND: Agg

services:
  robot_sim:
    <<: *node
    command:
      - /opt/ilc/ros2_ws/install/robot_sim/lib/robot_sim/robot_sim_node
      - --ros-args
      - -r
      - __node:=robot_sim
      - --params-file
      - /opt/ilc/ros2_ws/install/ilc_bringup/share/ilc_bringup/config/${SCENARIO:-ur5e_payload}.yaml
      - -p
      - use_sim_time:=true

  ilc_learner:
    <<: *node
    command:
      - /opt/ilc/ros2_ws/install/ilc_learner/lib/ilc_learner/ilc_learner_node
      - --ros-args
      - -r
      - __node:=ilc_learner
      - --params-file
      - /opt/ilc/ros2_ws/install/ilc_bringup/share/ilc_bringup/config/${SCENARIO:-ur5e_payload}.yaml
      - -p
      - use_sim_time:=true

  recorder:
    <<: *node
    command:
      - /opt/ilc/ros2_ws/install/ilc_recording/lib/ilc_recording/ilc-record
      - /data/mcap              # OUTPUT_DIR: one MCAP file per run, in the volume
      - --ros-args
      - -r
      - __node:=ilc_recorder
      - --params-file
      - /opt/ilc/ros2_ws/install/ilc_bringup/share/ilc_bringup/config/${SCENARIO:-ur5e_payload}.yaml
      - -p
      - use_sim_time:=true
    volumes:
      - mcap:/data

  topt_planner:               # last: its first reference finds the others subscribed
    <<: *node
    depends_on: [robot_sim, ilc_learner, recorder]
    command:
      - /opt/ilc/ros2_ws/install/topt_planner/lib/topt_planner/topt_planner_node
      - --ros-args
      - -r
      - __node:=topt_planner
      - --params-file
      - /opt/ilc/ros2_ws/install/ilc_bringup/share/ilc_bringup/config/${SCENARIO:-ur5e_payload}.yaml
      - -p
      - use_sim_time:=true

  ros2cli:                    # the apt ros2 command line of the base image, on the same network
    <<: *node
    profiles: [tools]
    entrypoint: ["/ros_entrypoint.sh"]
    command: ["ros2", "topic", "list"]
    volumes:
      - mcap:/data:ro

networks:
  ros:
    driver: bridge

volumes:
  mcap:
