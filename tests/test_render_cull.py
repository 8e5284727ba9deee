"""Back-face culling of closed, outward-wound meshes (texprep.render.scene.closed_outward): the
speed-up must never change a picture nor hide an inside-out or open surface."""

from __future__ import annotations

import numpy as np
from render_scenes import plane, sphere

from texprep.geometry.layout import apply_layout
from texprep.geometry.unwrap import project
from texprep.render.camera import Camera
from texprep.render.scene import RenderOptions, closed_outward, render
from texprep.samples.models import torus
from texprep.types import Mesh
from texprep.uv_options import uv_options


def test_closed_outward_answers_by_topology_and_winding():
    s = sphere(3)
    assert closed_outward(s)
    assert not closed_outward(Mesh(s.positions, s.indices[:, ::-1], normals=s.normals))  # inside out
    assert not closed_outward(Mesh(s.positions, s.indices[1:], normals=s.normals))  # a hole
    assert not closed_outward(plane())
    t = torus()
    seamed = apply_layout(t, project(t, uv_options("cylindrical")))  # UV seams split vertices
    assert seamed.n_vertices > t.n_vertices and closed_outward(seamed)


def test_culling_leaves_the_picture_as_an_unculled_render_draws_it():
    s = sphere(4)
    cam = Camera.view("front")
    # a hole on the far side: the mesh is open (not culled) but looks the same from the front
    centres = s.positions[s.indices].mean(axis=1)
    far = int(np.argmin(centres[:, 2]))
    holed = Mesh(s.positions, np.delete(s.indices, far, axis=0), normals=s.normals)
    assert closed_outward(s) and not closed_outward(holed)
    opts = RenderOptions(mode="normals", size=128, camera=cam)
    a = render(s, None, opts).image.astype(int)
    b = render(holed, None, opts).image.astype(int)
    assert np.abs(a - b).max() <= 2 and a.std() > 20


def test_an_inside_out_sphere_is_still_drawn():
    s = sphere(3)
    inv = Mesh(s.positions, s.indices[:, ::-1], normals=s.normals)
    img = render(inv, None, RenderOptions(mode="normals", size=96, camera=Camera.view("front"))).image.astype(int)
    grey = np.all(np.abs(img - img[0, 0]) < 3, axis=2)
    assert 0.3 < (~grey).mean() < 0.9
