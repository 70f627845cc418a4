"""Compiled D and Dᵀ W (meshlevel/_gradient.c) against the CSR products they replace."""

import numpy as np
import pytest

import meshlevel.discretization as DM
from meshlevel.explicit.discretization import mesh_discretization
from meshlevel.implicit.projection import projection_discretization
from meshlevel.shapes import icosphere

from test_implicit import sphere_levelset


def _both(disc, U, monkeypatch):
    J = disc.gradient(U)
    div = disc.divergence(J)
    with monkeypatch.context() as m:
        m.setattr(DM, "_gradient", None)
        J_ref = disc.gradient(U)
        div_ref = disc.divergence(J_ref)
    return J, J_ref, div, div_ref


@pytest.mark.skipif(DM._gradient is None, reason="C kernels not built")
@pytest.mark.parametrize("channels", [1, 3])
def test_kernels_equal_csr_on_mesh_and_band(channels, monkeypatch):
    rng = np.random.default_rng(3)
    V, F = icosphere(3)
    discs = [mesh_discretization(V, F), projection_discretization(sphere_levelset(24))]
    for disc in discs:
        U = rng.standard_normal((disc.n_nodes, channels))
        J, J_ref, div, div_ref = _both(disc, U, monkeypatch)
        assert J.shape == J_ref.shape and div.shape == div_ref.shape
        assert np.abs(J - J_ref).max() <= 1e-13 * np.abs(J_ref).max()
        assert np.abs(div - div_ref).max() <= 1e-12 * np.abs(div_ref).max()
        # Dᵀ W D annihilates constants: the divergence of the gradient of a constant is zero
        c = disc.divergence(disc.gradient(np.ones((disc.n_nodes, 1))))
        assert np.abs(c).max() < 1e-10 * np.abs(div_ref).max()
