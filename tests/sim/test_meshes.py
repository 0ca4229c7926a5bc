import numpy as np
import trimesh

from daa.sim.meshes import cluster_vertices, decimate_mesh_file, decimate_visual_meshes


def test_cluster_vertices_reaches_the_face_budget():
    sphere = trimesh.creation.icosphere(subdivisions=4)  # 5120 faces
    points, faces = cluster_vertices(np.asarray(sphere.vertices), np.asarray(sphere.faces), 500)
    assert len(faces) <= 500
    assert faces.max() < len(points)
    assert np.ptp(points, axis=0).min() > 1.5  # still a sphere of diameter ~2


def test_decimated_copy_is_cached_and_smaller(tmp_path):
    src = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=4).export(src)
    out = decimate_mesh_file(src, 300, tmp_path / "cache")
    again = decimate_mesh_file(src, 300, tmp_path / "cache")
    assert out == again and out.exists()
    assert len(trimesh.load(out).faces) <= 400


def test_only_meshes_used_by_visual_geoms_are_replaced(tmp_path):
    for name in ("vis", "col"):
        trimesh.creation.icosphere(subdivisions=3).export(tmp_path / f"{name}.stl")
    xml = f"""<mujoco><asset>
      <mesh name="vis" file="{tmp_path / 'vis.stl'}"/><mesh name="col" file="{tmp_path / 'col.stl'}"/>
    </asset><worldbody>
      <geom type="mesh" mesh="vis" contype="0" conaffinity="0" group="1"/>
      <geom type="mesh" mesh="col"/><geom type="mesh" mesh="col" contype="0" conaffinity="0"/>
    </worldbody></mujoco>"""
    out = decimate_visual_meshes(xml, 200, tmp_path / "cache")
    assert str(tmp_path / "cache") in out.split('name="vis"')[1].split("/>")[0]
    assert f'file="{tmp_path / "col.stl"}"' in out
    assert decimate_visual_meshes(xml, 0) == xml
