"""Physics, written once: the constitutive library (numpy and UFL from one code
path, :mod:`.models`), the transport laws and the linear coefficients of uniform
shear (:mod:`.transport`), the uniform state and its criterion (:mod:`.uniform`),
and the UFL residual of the balance equations with its steady reduced form
(:mod:`.forms`, which needs ufl). Importing this package imports neither dolfinx
nor ufl."""
