# Example of named meshes: any URDF or OBJ, scaled so its largest extent = max(size).
name: mesh_demo
table:
  top_z: 0.20
objects:
  - name: blob_042
    shape: mesh
    mesh: random_urdfs/042/042.urdf
    size: [0.06, 0.06, 0.06]
    position: [0.40, -0.06, on_table]
    mass_kg: 0.1
    rgba: [0.9, 0.6, 0.1, 1.0]
  - name: duck
    shape: mesh
    mesh: duck_vhacd.obj
    size: [0.07, 0.07, 0.07]
    position: [0.44, 0.07, on_table]
    mass_kg: 0.1
    rgba: [0.95, 0.85, 0.1, 1.0]
