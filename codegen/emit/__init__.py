"""emit - from a derivation to committed text: SymPy to CasADi, the kernel registry, CasADi C, templates."""
