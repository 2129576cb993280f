"""fem_band: stability and steady states of sheared granular fluids.

Layers (each importable on its own):

* :mod:`fem_band.physics.models`   -- constitutive library, written once for numpy and UFL;
* :mod:`fem_band.physics.uniform`  -- uniform shear, dynamic friction, the criterion;
* :mod:`fem_band.spectra.analytic` -- route 1, the 4x4 dispersion relation;
* :mod:`fem_band.spectra.chebyshev` -- route 2, Chebyshev collocation;
* :mod:`fem_band.spectra.fem`      -- route 3, UFL weak forms + SLEPc (needs dolfinx).

Importing this package does not import dolfinx: the numpy routes stay light.
"""

__version__ = "0.1.0"
