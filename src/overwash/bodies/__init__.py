"""Moving bodies: the piston wave paddle (prescribed motion)."""
