# Object families for the seeded clutter generator (panda_sim/clutter.py).
# Sizes in m, masses in kg. Every size keeps at least one horizontal width the Panda's
# 0.08 m opening can take (<= 0.07 m, leaving 5 mm each side).
# mesh_ids: inclusive range of pybullet_data/random_urdfs/NNN/NNN.urdf to draw from.
# 000-799 are the training/clutter set; 800-999 are RESERVED as unseen evaluation
# objects: only an evaluation family (see eval_families.yaml) names them.
families:
  box:
    shape: box
    weight: 1.0
    size_xy: [0.03, 0.065]    # each horizontal edge
    size_z: [0.03, 0.09]
    mass_kg: [0.05, 0.20]
    lateral_friction: 1.0
  cylinder:
    shape: cylinder
    weight: 1.0
    size_xy: [0.03, 0.065]    # diameter
    size_z: [0.04, 0.10]      # height
    mass_kg: [0.05, 0.20]
    lateral_friction: 1.0
  mesh:
    shape: mesh
    weight: 1.0
    size_max: [0.045, 0.07]   # largest extent after uniform scaling
    mass_kg: [0.05, 0.15]
    lateral_friction: 1.0
    mesh_ids: [0, 799]        # 800-999 reserved for evaluation
