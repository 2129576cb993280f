"""The nonlinear initial-value problem on the channel periodic along the flow (docs/dynamics2d.md)."""
