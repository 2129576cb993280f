"""The nonlinear initial-value problem (docs/dynamics.md): perturbed uniform shear evolved
by PETSc TS from the one UFL residual, to its final state."""
