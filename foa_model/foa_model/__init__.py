"""The one FOA model of the stack: eq. 9, its Jacobians and nuisance sensitivities, the noise
of eqs. 11-12, the effective FOA variance, the constant-velocity motion model, and the window
Fisher information / CRLB. Used by the estimator and the planner (the simulator's truth channel
is separate code on purpose)."""
