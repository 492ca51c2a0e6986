# The IMA cell (Pupa et al., Sec. VII-A) as the UR10e's planning scene: base frame of the robot,
# which stands 0.75 m above the floor on the AMR. The C24-E machine in front (+x), the wagon of
# reels behind to the left. The AMR the arm is mounted on is not here: the base link sits on
# it (the cameras see it: scenario.toml). Box dimensions are full side lengths.
world:
  collision_objects:
    - id: machine
      primitives:
        - type: box
          dimensions: [0.85, 6.0, 1.8]
      primitive_poses:
        - position: [1.575, 0.0, 0.15]
          orientation: [0, 0, 0, 1]
    - id: wagon
      primitives:
        - type: box
          dimensions: [0.7, 0.8, 0.85]
      primitive_poses:
        - position: [-0.95, 0.4, -0.325]
          orientation: [0, 0, 0, 1]
