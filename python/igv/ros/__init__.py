"""ROS 1 integration: the IGV node, conversions between ROS messages and the project's types, and the
simulator bridge (paper Sec. III-C: a GPU workstation runs perception, mapping and planning as the ROS
master; the robot runs motion).

The core package never imports rospy. The modules here that need it (``node``, ``bridge``) import it
lazily inside the functions and classes that talk to a master; ``convert``, ``sync``, ``config``,
``control`` and ``publish`` are pure Python/numpy and work on rospy messages and on rosbags messages
alike (they read message fields by name).
"""
