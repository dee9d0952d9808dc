"""Bodies: the piston paddle's prescribed motion; the plate's free-free modes and the exact
modal-oscillator integrator (the fluid coupling of the plate is not built yet)."""
