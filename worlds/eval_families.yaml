# Unseen evaluation objects: random_urdfs 800-999 (never used by families.yaml).
families:
  mesh_eval:
    shape: mesh
    weight: 1.0
    size_max: [0.045, 0.07]
    mass_kg: [0.05, 0.15]
    lateral_friction: 1.0
    mesh_ids: [800, 999]
