# fieldplan demo motion-plan request (MoveIt MotionPlanRequest subset).
# Start: gripper pointing down, tcp 10 cm above the table at (0.55, +0.28) beside the bin.
# Goal:  the same arm shape turned by joint1 so the tcp is inside the bin at (0.55, -0.28, 0.10).
# Start and goal differ only in joint1 (+-0.4709 rad): the straight joint-space line
# sweeps the gripper at constant height through the bin's +y wall, so pure gradient
# descent stalls against that wall; a plan must lift the gripper over the 0.30 m rim.
group_name: arm
start_state:
  joint_state:
    name: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
    position: [0.4709, 1.0543, 0.0, 1.1658, 0.0, 0.9215, 0.0]
goal_constraints:
  - joint_constraints:
      - {joint_name: joint1, position: -0.4709, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
      - {joint_name: joint2, position: 1.0543, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
      - {joint_name: joint3, position: 0.0, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
      - {joint_name: joint4, position: 1.1658, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
      - {joint_name: joint5, position: 0.0, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
      - {joint_name: joint6, position: 0.9215, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
      - {joint_name: joint7, position: 0.0, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}
allowed_planning_time: 5.0
max_velocity_scaling_factor: 1.0
