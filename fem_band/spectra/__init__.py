"""The spectrum of uniform shear by three independent routes — the analytical
4×4 dispersion relation (:mod:`.analytic`, :mod:`.quartic`), Chebyshev
collocation (:mod:`.chebyshev`) and FEM + SLEPc (:mod:`.fem`) — with their result
types (:mod:`.result`) and the dispatcher (:mod:`.dispatch`). Importing this
package does not import dolfinx (only :mod:`.fem` does)."""
