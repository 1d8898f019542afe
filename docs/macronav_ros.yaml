# Parameters of `macronav ros` (ROS parameter-file layout; a flat mapping works too). Defaults shown.
macronav:
  ros__parameters:
    map_topic: /map                  # nav_msgs/OccupancyGrid
    odom_topic: /odom                # nav_msgs/Odometry (used when pose_topic is empty)
    pose_topic: ""                   # geometry_msgs/PoseStamped pose instead of odometry
    goal_topic: /goal_pose           # geometry_msgs/PoseStamped, e.g. RViz "2D Goal Pose"
    waypoint_topic: /macronav/waypoint
    path_topic: /macronav/path
    graph_topic: /macronav/graph
    status_topic: /macronav/status
    frame_id: map                    # poses, goals and the map must be in this frame
    rate_hz: 1.0                     # planning rate; 0 plans only when the last waypoint is reached
    reach_tolerance_m: 0.3           # a waypoint is reached within this distance (then the node plans again)
    goal_tolerance_m: 0.3            # status "reached" within this distance of the goal
    pose_timeout_s: 1.0              # poses older than this are rejected
    max_decisions: 300               # status "failed" after this many decisions
    seed: 0                          # candidate sampling seed
