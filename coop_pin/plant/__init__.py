"""The closed-chain plant: constraints, dynamics, integrators, sensors, initial states."""
