"""overwash: ISPH wave basin with a floating elastic plate and overwash."""
__version__ = "0.1.0"
