# fieldplan demo planning scene (MoveIt PlanningScene subset), frame: base.
# A table in front of the arm (top at z = 0, 10 cm clear of the base plate) and
# an open bin on it: floor 2 cm, walls 28 cm high (top at z = 0.30), inner 0.26 x 0.26 m,
# centred at (0.55, -0.28). Lengths [m]; orientation quaternions [x, y, z, w].
name: fieldplan_demo
world:
  collision_objects:
    - id: table
      header: {frame_id: base}
      primitives:
        - {type: box, dimensions: [0.80, 1.40, 0.04]}
      primitive_poses:
        - {position: [0.65, 0.0, -0.02], orientation: [0.0, 0.0, 0.0, 1.0]}
    - id: bin
      header: {frame_id: base}
      primitives:
        - {type: box, dimensions: [0.30, 0.30, 0.02]}   # floor
        - {type: box, dimensions: [0.30, 0.02, 0.28]}   # wall -y
        - {type: box, dimensions: [0.30, 0.02, 0.28]}   # wall +y (faces the start)
        - {type: box, dimensions: [0.02, 0.26, 0.28]}   # wall -x (near the robot)
        - {type: box, dimensions: [0.02, 0.26, 0.28]}   # wall +x
      primitive_poses:
        - {position: [0.55, -0.28, 0.01], orientation: [0.0, 0.0, 0.0, 1.0]}
        - {position: [0.55, -0.42, 0.16], orientation: [0.0, 0.0, 0.0, 1.0]}
        - {position: [0.55, -0.14, 0.16], orientation: [0.0, 0.0, 0.0, 1.0]}
        - {position: [0.41, -0.28, 0.16], orientation: [0.0, 0.0, 0.0, 1.0]}
        - {position: [0.69, -0.28, 0.16], orientation: [0.0, 0.0, 0.0, 1.0]}
