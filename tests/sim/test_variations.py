import colorsys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from daa.data.schema import LIGHTINGS, NAMED_BACKGROUNDS
from daa.errors import UnknownNameError
from daa.sim.variations import (
    LIGHTING,
    MIN_CLOTH_SATURATION,
    TABLECLOTH,
    apply_lighting,
    apply_tablecloth,
    sample_tablecloth,
)

SCENE = """<mujoco><asset/><worldbody><light name="old" dir="0 0 -1"/>
<geom name="table_visual" type="box" size="1 1 0.1" rgba="1 1 1 1"/></worldbody></mujoco>"""


@pytest.mark.parametrize("name", LIGHTINGS)
def test_lighting_replaces_the_lights(name):
    root = ET.fromstring(SCENE)
    apply_lighting(root, name)
    lights = root.find("worldbody").findall("light")
    assert [light.get("name") for light in lights] == ["daa_key_light"]
    assert lights[0].get("diffuse") == " ".join(f"{v:g}" for v in LIGHTING[name].diffuse)
    assert root.find("visual/headlight").get("ambient") == " ".join(f"{v:g}" for v in LIGHTING[name].ambient)


@pytest.mark.parametrize("name", NAMED_BACKGROUNDS)
def test_tablecloth_dresses_the_table(name):
    root = ET.fromstring(SCENE)
    apply_tablecloth(root, name)
    table = [g for g in root.iter("geom") if g.get("name") == "table_visual"][0]
    assert table.get("material") == "daa_cloth" and "rgba" not in table.attrib
    assert root.find("asset/texture").get("rgb1") == TABLECLOTH[name]["rgb1"]


def test_a_random_tablecloth_is_never_gray_and_is_the_seeds():
    draws = [sample_tablecloth(np.random.default_rng(s)) for s in range(300)]
    colours = [d[k] for d in draws for k in ("rgb1", "rgb2", "markrgb") if k in d]
    saturation = [colorsys.rgb_to_hsv(*map(float, c.split()))[1] for c in colours]
    assert min(saturation) >= MIN_CLOTH_SATURATION - 1e-3  # the held-out gray has 0
    assert {d["builtin"] for d in draws} == {"flat", "checker", "gradient"}
    assert len({d["rgb1"] for d in draws}) == 300
    assert sample_tablecloth(np.random.default_rng(7)) == draws[7]
    root = ET.fromstring(SCENE)
    apply_tablecloth(root, "random", texture=draws[0])
    assert root.find("asset/texture").get("rgb1") == draws[0]["rgb1"]
    with pytest.raises(ValueError, match="drawn texture"):
        apply_tablecloth(ET.fromstring(SCENE), "random")


def test_unknown_variation_names_the_valid_ones():
    with pytest.raises(UnknownNameError, match="easy"):
        apply_lighting(ET.fromstring(SCENE), "dark")
    with pytest.raises(UnknownNameError, match="yellow"):
        apply_tablecloth(ET.fromstring(SCENE), "blue")


def test_variations_reach_the_compiled_scene_and_the_image(grasp_env):
    env = grasp_env.unwrapped
    means = {}
    for lighting, background in (("easy", "green"), ("difficult", "green"), ("easy", "yellow")):
        obs, _ = grasp_env.reset(seed=2, options={"lighting": lighting, "background": background})
        m = env.scene.mj_model
        np.testing.assert_allclose(m.light_diffuse[0], LIGHTING[lighting].diffuse, atol=1e-6)
        means[(lighting, background)] = obs["observation.images.left"].reshape(-1, 3).mean(0)
    assert means[("difficult", "green")].sum() < means[("easy", "green")].sum()  # darker
    yellow, green = means[("easy", "yellow")], means[("easy", "green")]
    assert yellow[0] > green[0] + 10  # a yellow cloth has far more red than a green one


def test_a_random_tablecloth_changes_only_the_cloth_and_is_drawn_again_from_the_seed(grasp_env):
    env = grasp_env.unwrapped
    obs, _ = grasp_env.reset(seed=3)
    green = (env.episode_spec.instruction, env.episode_spec.poses["object"][0], obs["observation.state"])
    images = []
    for _ in range(2):
        obs, _ = grasp_env.reset(seed=3, options={"background": "random"})
        images.append(obs["observation.images.left"])
        spec = env.episode_spec
        assert (spec.instruction, spec.poses["object"][0].tolist()) == (green[0], green[1].tolist())
        np.testing.assert_array_equal(obs["observation.state"], green[2])
    np.testing.assert_array_equal(images[0], images[1])  # the seed's cloth, drawn again
    drawn = env.episode_meta().extra["details"]["tablecloth"]  # the dataset records it
    assert env.scene.mj_model.tex("daa_cloth") is not None and drawn == spec.extra["tablecloth"]
    grasp_env.reset(seed=4, options={"background": "random"})
    assert env.episode_meta().extra["details"]["tablecloth"] != drawn  # another seed, another cloth


def test_clutter_adds_distractors_away_from_an_unchanged_task_layout(grasp_env):
    from daa.sim.clutter import CLEARANCE, DISTRACTORS

    env = grasp_env.unwrapped
    grasp_env.reset(seed=5)
    plain = env.episode_spec
    grasp_env.reset(seed=5, options={"clutter": "some"})
    cluttered = env.episode_spec
    assert cluttered.instruction == plain.instruction  # the same episode, with distractors
    np.testing.assert_array_equal(cluttered.poses["object"][0], plain.poses["object"][0])
    distractors = [n for n in env.scene.objects if n.startswith("clutter")]
    assert len(distractors) == DISTRACTORS["some"] == len(cluttered.extra["clutter"])
    target = plain.poses["object"][0][:2]
    for name in distractors:
        pos = env.scene.body_pose(name)[0]
        assert np.linalg.norm(pos[:2] - target) >= CLEARANCE - 0.01  # resting where drawn
        assert pos[2] > 0.8  # on the table
    meta = env.episode_meta()
    assert meta.clutter == "some" and len(meta.extra["details"]["clutter"]) == 3
    grasp_env.reset(seed=5)
    assert not [n for n in env.scene.objects if n.startswith("clutter")]  # gone again
    with pytest.raises(UnknownNameError, match="some"):
        grasp_env.reset(seed=5, options={"clutter": "lots"})


@pytest.mark.parametrize(("field", "value", "default"), [("clutter", "some", "none"), ("table_height", "high", "standard")])
def test_a_dataset_from_before_a_variation_field_reads_as_its_default(field, value, default):
    from daa.data.episode import meta_from_row, meta_to_row
    from daa.data.schema import EpisodeMeta

    row = meta_to_row(EpisodeMeta(task_group="grasp", **{field: value}))
    assert getattr(meta_from_row(row), field) == value
    del row[field]  # written before the field existed
    assert getattr(meta_from_row(row), field) == default


def test_table_height_moves_the_table_and_every_object_and_the_expert_still_succeeds(grasp_env):
    from daa.sim.experts import rollout
    from daa.sim.scene import TABLE_TOP_Z
    from daa.sim.variations import TABLE_HEIGHT

    env = grasp_env.unwrapped
    grasp_env.reset(seed=5)
    plain = env.episode_spec
    rest = env.scene.body_pose("object")[0]
    for height in ("low", "high"):
        frames, success = rollout(grasp_env, 5, options={"table_height": height})
        spec, dz = env.episode_spec, TABLE_HEIGHT[height]
        assert spec.instruction == plain.instruction and abs(dz) >= 0.02
        assert env.scene.table_top == pytest.approx(TABLE_TOP_Z + dz)
        table = env.scene.mj_model.geom("table_collision")
        top = env.scene.mj_data.geom_xpos[table.id][2] + table.size[2]
        assert top == pytest.approx(TABLE_TOP_Z + dz, abs=1e-6)  # the compiled table itself
        np.testing.assert_allclose(spec.poses["object"][0], plain.poses["object"][0] + (0, 0, dz))
        assert success, height  # the expert plans every height from this table's top
        assert env.episode_meta().table_height == height
    grasp_env.reset(seed=5, options={"table_height": "low"})
    grasp_env.reset(seed=5)  # and back to the standard table, object at rest where it was
    np.testing.assert_allclose(env.scene.body_pose("object")[0], rest, atol=1e-6)
    with pytest.raises(UnknownNameError, match="standard"):
        grasp_env.reset(seed=5, options={"table_height": "tall"})
