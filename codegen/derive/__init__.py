"""derive - the symbolic stages (SymPy): kinematics, free dynamics, the reduced model and the parameterization σ."""
