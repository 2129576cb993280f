"""The bottom layer: errors, JSON safety and :mod:`.compat`, the one gate to the
PETSc stack and to dolfinx's version differences. Importing this package does
not import dolfinx (only :mod:`.compat` does)."""
