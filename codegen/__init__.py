"""Model, laws, simulation and C emission (the symbolic core of quadgen)."""
