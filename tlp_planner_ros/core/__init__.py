"""
The ROS-free planning core of tlp_planner_ros (never imports rclpy).

Data flows one way: a path (:mod:`.paths`) and limits (:mod:`.limits`) become constraints
on a grid (:mod:`.constraints`, :mod:`.dynamics`), linear programs (:mod:`.lp`) solved by
Algorithm 1 (:mod:`.tlp`), a profile timed exactly (:mod:`.profile`, :mod:`.timeline`,
:mod:`.oscillation`), samples at the interpolation rate (:mod:`.trajectory`) and their
verification (:mod:`.verify`). :func:`.planner.plan` runs the whole chain.
"""
