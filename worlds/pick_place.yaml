# The pick-and-place table: three objects pulled 0.10 m towards the robot so
# the eye-in-hand camera at the observation pose (x = 0.385 m, 0.35 m above the table)
# sees them almost straight down (off-axis 4°..12°), and the hand hanging at x = 0.307 m
# does not hide them.
# Units: m, rad, kg. `z: on_table` puts the object's lowest point on the table top.
name: pick_place
table:
  top_z: 0.20                 # m, table top in world (= panda_link0)
  x_range: [0.20, 0.70]       # m, the table's extent in world x
  y_range: [-0.30, 0.30]      # m
  lateral_friction: 0.8
  rgba: [0.72, 0.58, 0.42, 1.0]
objects:
  - name: red_cube            # 40 mm cube
    shape: box
    size: [0.04, 0.04, 0.04]
    position: [0.36, -0.10, on_table]
    mass_kg: 0.08
    lateral_friction: 1.0
    rgba: [0.85, 0.10, 0.10, 1.0]
  - name: green_cylinder      # diameter 60 mm, height 80 mm, upright
    shape: cylinder
    size: [0.06, 0.06, 0.08]
    position: [0.42, 0.09, on_table]
    mass_kg: 0.15
    lateral_friction: 1.0
    rgba: [0.10, 0.70, 0.15, 1.0]
  - name: blue_cube           # 50 mm cube turned about z
    shape: box
    size: [0.05, 0.05, 0.05]
    position: [0.46, -0.03, on_table]
    yaw: 0.5                  # rad about world z
    mass_kg: 0.10
    lateral_friction: 1.0
    rgba: [0.10, 0.25, 0.85, 1.0]
