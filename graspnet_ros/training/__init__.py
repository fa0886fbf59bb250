"""Training of the GraspNet detector on synthetic pybullet scenes.

gripper   the Panda hand as boxes in the grasp frame (labelling geometry)
labels    GraspNet-style grasp labels: quality (friction level), width, collision, tolerance
scenes    seeded random table scenes, complete geometry, eye-in-hand camera views
dataset   torch Dataset over the generated scene files
loss      label matching to seeds/views and the graspnet-baseline loss
metrics   top-K precision of predicted grasps judged by labels
"""
