import xml.etree.ElementTree as ET

import numpy as np
import pytest

from daa.data.schema import BACKGROUNDS, LIGHTINGS
from daa.errors import UnknownNameError
from daa.sim.variations import LIGHTING, TABLECLOTH, apply_lighting, apply_tablecloth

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


@pytest.mark.parametrize("name", BACKGROUNDS)
def test_tablecloth_dresses_the_table(name):
    root = ET.fromstring(SCENE)
    apply_tablecloth(root, name)
    table = [g for g in root.iter("geom") if g.get("name") == "table_visual"][0]
    assert table.get("material") == "daa_cloth" and "rgba" not in table.attrib
    assert root.find("asset/texture").get("rgb1") == TABLECLOTH[name]["rgb1"]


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
