# The UR10e cell of `hrc bench replan`, as a MoveIt planning scene (base frame of the robot,
# metres): a table in front of the robot, a machine to its right, the floor. Box dimensions are
# full side lengths.
world:
  collision_objects:
    - id: table
      primitives:
        - type: box
          dimensions: [0.8, 0.8, 0.9]
      primitive_poses:
        - position: [0.75, 0.6, -0.5]
          orientation: [0, 0, 0, 1]
    - id: machine
      primitives:
        - type: box
          dimensions: [0.6, 0.5, 1.4]
      primitive_poses:
        - position: [0.6, -1.0, 0.0]
          orientation: [0, 0, 0, 1]
    - id: floor
      primitives:
        - type: box
          dimensions: [4.0, 4.0, 0.1]
      primitive_poses:
        - position: [0.0, 0.0, -1.0]
          orientation: [0, 0, 0, 1]
