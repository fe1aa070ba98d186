# tf_publisher_node parameters (values equal the defaults declared in
# morphoarms_ros/description/tf_tree.py): the built-in stand-in for robot_state_publisher.
tf_publisher_node:
  ros__parameters:
    robot_description: ""  # URDF (empty: the one 'morphoarms description' prints, from config/)
    scene: "paper_task"  # Ball and box on /scene_markers; world -> odom at the start pose ('none': neither)
    world_frame: "world"  # Frame of the scene and of the twin's poses
    odom_frame: "odom"  # The kinematic estimate's frame (gait_node frame.odom)
    twin_frame: "twin/base_link"  # Frame of the twin's ground-truth body pose
    publish_odom: true  # odom -> base_link on /tf from /body_odom
    robot_state: true  # /robot_description, the URDF on /tf_static and /tf (false: robot_state_publisher does it)
