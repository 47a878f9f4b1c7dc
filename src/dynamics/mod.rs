//! Dynamics: the step plan, the integrator, damping, the time-step bound.
