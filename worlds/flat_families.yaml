# Flat and thin objects (under 20 mm tall), for evaluation in the sim and for the training
# mix: the network's hardest case, since a lone flat object rises only a little above the
# table. Sizes in m, masses in kg; every object keeps a horizontal width the Panda's
# 0.08 m opening can take (<= 0.065 m).
families:
  plate:
    shape: box
    weight: 1.0
    size_xy: [0.03, 0.065]    # each horizontal edge
    size_z: [0.008, 0.02]     # thickness
    mass_kg: [0.03, 0.12]
    lateral_friction: 1.0
  lying_cylinder:
    shape: cylinder
    weight: 1.0
    lying: true               # on its side: its height is its diameter
    size_xy: [0.012, 0.02]    # diameter
    size_z: [0.04, 0.08]      # length
    mass_kg: [0.02, 0.08]
    lateral_friction: 1.0
