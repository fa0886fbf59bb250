"""Shared small generated scene for the training tests (one pybullet build + label run)."""

import pytest

from graspnet_train.scenes import SceneConfig, generate_scene, save_scene, scene_path

SMALL = dict(min_objects=2, max_objects=2, num_views=2, grasp_spacing=0.02)


@pytest.fixture(scope="session")
def small_cfg():
    return dict(SMALL)


@pytest.fixture(scope="session")
def small_scene_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("grasp_scenes")
    data = generate_scene(3, SceneConfig(**SMALL))
    save_scene(data, scene_path(root, 3))
    val = generate_scene(100_003, SceneConfig(split="val", **SMALL))
    save_scene(val, scene_path(root, 100_003))
    return root, data
