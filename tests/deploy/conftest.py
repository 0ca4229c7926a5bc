import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

SMALL = ["language.encoder=hash", "language.dim=32", "gaze.image_height=48", "gaze.image_width=64",
         "gaze.grid_rows=6", "gaze.grid_cols=8", "fovea.size=32", "train.batch_size=4"]


@pytest.fixture(scope="session")
def run(tmp_path_factory):
    """A tiny run (gaze predictor and policy, one step each) on 36 x 64 images."""
    import torch

    from daa.config import preset
    from daa.data.schema import Schema
    from daa.data.synthetic import write_sample_dataset
    from daa.train import train

    root = tmp_path_factory.mktemp("deploy")
    data = write_sample_dataset(root / "ds", episodes=4, length=12, schema=Schema(image_height=36, image_width=64))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        train(preset("tiny").override(SMALL), data, root / "run", "all", max_steps=1, progress=False,
              tensorboard=False)
    finally:
        torch.set_num_threads(threads)
    return root / "run"
