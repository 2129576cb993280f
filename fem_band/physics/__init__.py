"""Physics, written once: the constitutive library (numpy and UFL from one code
path), the uniform state and its criterion, and the UFL residual of the balance
equations (:mod:`.forms`, which needs ufl). Importing this package imports
neither dolfinx nor ufl."""
