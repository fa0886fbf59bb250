"""Training and evaluation of the GraspNet detector on generated pybullet scenes.

scenes      seeded random table scenes, complete geometry, eye-in-hand camera views
labels      GraspNet-style grasp labels: quality (friction level), width, collision, tolerance
dataset     torch Dataset over the generated scene files
loss        label matching to seeds and views, and the graspnet-baseline loss
batchnorm   batch-norm statistics recalibrated on training views
metrics     top-K precision of predicted grasps judged by the labels
pose_judge  predicted poses judged against scene geometry
physics_labels  grasps tried by a floating Panda hand in pybullet (labels checked)
distributed torchrun / DistributedDataParallel: process group, batch shards, rank 0 writes
"""
