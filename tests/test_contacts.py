import numpy as np
import pytest
from conftest import OBJECTS

import drake_grasp as dg
from drake_grasp.contacts import ray_directions


def test_ray_directions_follow_the_sections():
    alpha, _, d = ray_directions(10, 5)
    assert d.shape == (18, 72, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    # Every section is a great circle through the +-y poles, normal to N1 = (-cos a, 0, sin a).
    n1 = np.stack([-np.cos(alpha), np.zeros_like(alpha), np.sin(alpha)], axis=-1)
    np.testing.assert_allclose(np.einsum("sk,snk->sn", n1, d), 0, atol=1e-12)
    np.testing.assert_allclose(d[:, 18], np.tile([0, 1, 0], (18, 1)), atol=1e-12)
    # Ray i + n/2 is opposite ray i.
    np.testing.assert_allclose(d[:, 36:], -d[:, :36], atol=1e-12)


def test_beta_step_must_give_an_even_count():
    with pytest.raises(dg.OptionsError, match="even number of rays"):
        ray_directions(10, 7)
    with pytest.raises(dg.OptionsError, match="alpha step"):
        ray_directions(0, 5)


@pytest.mark.parametrize("refine", [True, False])
def test_ball_contacts_at_the_radius(refine):
    shape = dg.analyze_object(OBJECTS / "ball.obj", pitch=0.0015)
    contacts = dg.sample_contacts(shape, refine=refine)
    assert contacts.hit.all()
    err = np.abs(contacts.distances - 0.03)
    assert err.max() < (0.0005 if refine else shape.pitch)


@pytest.mark.parametrize("refine", [True, False])
def test_ball_every_ray_perpendicular(refine):
    shape = dg.analyze_object(OBJECTS / "ball.obj", pitch=0.0015)
    contacts = dg.sample_contacts(shape, refine=refine)
    search = dg.find_couples(contacts)
    assert search.perpendicular.all()


def test_outermost_surface_of_a_hollow_shape():
    import trimesh

    outer = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    inner = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    inner.invert()
    shell = trimesh.util.concatenate([outer, inner])
    shape = dg.analyze_object(mesh=shell, pitch=0.001)
    contacts = dg.sample_contacts(shape)
    # The farthest intersection is on the outer sphere, not the inner one.
    assert np.abs(contacts.distances - 0.03).max() < 0.0006
