# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
# ---

# %% [markdown]
# # A tour of fem_band, as code
#
# The README's tour of `fem-band`, written as a literate script in the
# "percent" format (the cells open with `# %%`; `jupytext --to notebook
# examples/tour.py` makes a notebook of it). Every cell checks what it
# computes against an answer it did not compute the same way: the analytical
# dispersion relation (route 1), a closed form, or a number the README prints.
# A failed `assert` stops the tour: `tests/examples/test_tour.py` runs it.
#
# Run it from the repository root with the package on the path:
#
#     PYTHONPATH=$PWD python examples/tour.py

# %%
import contextlib
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from fem_band.app.cli.main import main
from fem_band.physics.loose_hess import loose_hess
from fem_band.physics.models import model_descriptions
from fem_band.physics.uniform import UniformState, beta_d, critical_densities, dbeta_d, neutral_gap
from fem_band.spectra.dispatch import spectrum

#: where the files go (the test gives its own directory)
OUT = Path(os.environ.get("FEM_BAND_TOUR_OUT") or tempfile.mkdtemp(prefix="fem_band-tour-"))


def fem_band(*argv: str) -> dict:
    """``fem-band ARGV --json`` in this process: its one JSON object (exit status 0 asserted)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main([*argv, "--json"])
    assert code == 0, (argv, code)
    return json.loads(buf.getvalue())


def rel(a: complex, b: complex) -> float:
    return abs(a - b) / abs(b)


# %% [markdown]
# ## `eig`: the leading eigenvalues of uniform shear
#
# Perturbations X̂(y) e^{ωt}: Re ω > 0 grows, Im ω ≠ 0 travels, and the mode
# number n counts the half-wavelengths of the density eigenfunction across the
# gap. The three routes are independent implementations; the FEM is the engine.

# %%
state = UniformState("A", nu=0.5, H=50.0, e=0.9)
fem = spectrum(state, 6, method="fem")
analytic = spectrum(state, 6, method="analytic")
cheb = spectrum(state, 6, method="chebyshev")
lead = fem.modes[0]
print("FEM leader:", lead.value, "mode", lead.n, lead.kind)
assert fem.complete and lead.n == 1 and lead.kind == "stationary" and lead.value.real > 0
for other in (analytic, cheb):
    for a, b in zip(fem.modes, other.modes):
        assert rel(a.value, b.value) < 1e-9, (a.value, b.value)
assert abs(lead.value.real - 3.38275140688e-4) < 1e-15  # the README's number

# %% [markdown]
# The gap is unstable because it exceeds the closed-form neutral gap H_1 of
# the stationary mode n = 1 (docs/physics.md, (5.1)); at H_1 itself route 1's
# leading growth rate vanishes.

# %%
H1 = float(neutral_gap("A", 0.5, 0.9, n=1))
print("H_1 =", H1)
assert abs(H1 - 37.206074) < 1e-6 and 50.0 > H1
at_h1 = spectrum(UniformState("A", nu=0.5, H=H1, e=0.9), 2, method="analytic").modes[0].value
assert abs(at_h1) < 1e-12, at_h1

# %% [markdown]
# Model A_d at low density has a travelling leader (n = 5), found by Chebyshev
# collocation and confirmed by route 1.

# %%
ad = UniformState("Ad", nu=0.1, H=100.0, e=0.9)
w_c = spectrum(ad, 4, method="chebyshev").modes[0]
w_a = spectrum(ad, 4, method="analytic").modes[0]
print("Ad leader:", w_c.value, "mode", w_c.n, w_c.kind)
assert w_c.n == 5 and w_c.kind == "travelling" and rel(w_c.value, w_a.value) < 1e-8
assert abs(w_c.value.real - 1.2084e-2) < 1e-6 and abs(abs(w_c.value.imag) - 0.17467) < 1e-5

# %% [markdown]
# ## `criterion`: where the dynamic friction turns
#
# The critical densities ν_cr where dβ_d/dν changes sign (β_d = √(f2 f5)/f1);
# the Loose–Hess criterion from the model's stresses gives the same ν_cr at
# n = 1 (Bagnold scaling), and another one for a shear-thickening rheology.

# %%
(nu_cr,) = critical_densities("B", 0.9)
print("model B: nu_cr =", nu_cr, "beta_d =", float(beta_d("B", nu_cr, 0.9)))
assert abs(nu_cr - 0.2351107386) < 1e-9
assert np.sign(dbeta_d("B", nu_cr - 1e-4, 0.9)) == -np.sign(dbeta_d("B", nu_cr + 1e-4, 0.9))
assert np.allclose(loose_hess("B", 0.9, 1.0).nu_cr, [nu_cr], atol=1e-9, rtol=0)
c2 = loose_hess("C", 0.9, 2.0)
print("model C, n = 2: nu_cr =", c2.nu_cr)
assert abs(c2.nu_cr[0] - 0.2690043263) < 1e-9

# %% [markdown]
# ## `models`: the constitutive library

# %%
names = model_descriptions()
print(", ".join(names))
assert {"A", "Ad", "A0", "B", "C", "D", "E", "A_chip"} <= set(names)

# %% [markdown]
# ## `band`: a shear-banded steady state
#
# Continued from its bifurcation point H_1 to H = 50. Its dynamic friction lies
# below the uniform one (model A; docs/findings.md §2 has models where it does
# not), its bifurcation point is the closed form, and it is stable.

# %%
band = fem_band("band", "--model", "A", "--nu", "0.5", "--H", "50", "--out", str(OUT / "band"))
print("beta_d =", band["beta_d"], "uniform", band["beta_d_uniform"], "stable", band["stable"])
assert abs(band["beta_d"] - 0.267198564749) < 1e-11  # the README's number (FEM and solve_bvp agree to 3.5e-14)
assert abs(band["beta_d_uniform"] - float(beta_d("A", 0.5, 0.9))) < 1e-14
assert abs(band["H_bifurcation"] - H1) < 1e-9 and band["stable"] and band["resolved"]
assert abs(band["checks"]["mass_error"]) < 1e-12  # the mean density is the uniform one
assert (OUT / "band.csv").is_file() and (OUT / "band.xdmf").is_file()

# %% [markdown]
# ## `branch`: the whole banded branch
#
# Model A's mode 1 bifurcates supercritically: from H_1 on, every state is
# stable and its β_d falls below the uniform value as the band grows.

# %%
branch = fem_band("branch", "--model", "A", "--nu", "0.5", "--Hmax", "60")
H = np.array([st["H"] for st in branch["states"]])
bd = np.array([st["beta_d"] for st in branch["states"]])
print(f"{H.size} states from H = {H[0]:.4f} to {H[-1]:.4f}; beta_d from {bd[0]:.8f} to {bd[-1]:.8f}")
assert branch["all_stable"] and not branch["folds"] and abs(branch["H_bifurcation"] - H1) < 1e-9
assert np.all(np.diff(H) > 0) and np.all(np.diff(bd) < 0) and np.all(bd < branch["beta_d_uniform"])

# %% [markdown]
# ## `eig --kx`: perturbations along the flow
#
# At k_x ≠ 0 the FEM route and the Chebyshev k_x route (written by hand from
# the 2D equations, sharing no code with the FEM) give the same leader.

# %%
kx_fem = fem_band("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--kx", "0.5", "--nev", "2")
kx_cheb = fem_band(
    "eig", "--model", "A", "--nu", "0.5", "--H", "50", "--kx", "0.5", "--nev", "2", "--method", "chebyshev"
)
wf, wc = (complex(d["eigenvalues"][0]["real"], abs(d["eigenvalues"][0]["imag"])) for d in (kx_fem, kx_cheb))
print("k_x = 0.5: FEM", wf, " Chebyshev", wc)
assert kx_fem["complete"] and kx_cheb["complete"] and rel(wf, wc) < 1e-9

# %% [markdown]
# ## `scene`: a figure of the paper
#
# fig8 (β_d against ν for A, A0, Ad, with the onset ν_cr) is closed forms only;
# its key numbers are the criterion's.

# %%
buf = io.StringIO()
with contextlib.redirect_stderr(buf):
    code = main(["scene", "fig8", "--out", str(OUT / "scenes"), "--no-cache", "--quiet"])
assert code == 0, buf.getvalue()
fig8 = json.loads((OUT / "scenes" / "fig8.json").read_text())
print("fig8 files:", fig8["files"])
assert all((OUT / "scenes" / f).is_file() for f in fig8["files"])
for curve in fig8["key_numbers"]["curves"].values():
    want = critical_densities(curve["model"], curve["e"])
    assert np.allclose(curve["nu_cr"], want, atol=1e-12, rtol=0), (curve, want)

# %%
print("tour done; files in", OUT)
