"""The ISPH step: predictor, free surface, pressure Poisson solve, corrector, shifting."""
