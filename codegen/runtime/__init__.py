"""runtime - a generated model at run time: compiling it, loading its binding, runs and the real-time loop (no SymPy, no CasADi)."""
