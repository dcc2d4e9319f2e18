"""certification - where the paper's conditions hold: σ's singularities (Figure 6) and Theorem 2.1 over a region.

singularities.py maps where det ψ_q' = 0 and where σ stops existing; certify.py checks the theorem,
proved by interval arithmetic (gain_bounds.py over interval.py) or, where that cannot be done, sampled
on a grid from the compiled C (sampled_bounds.py, evidence rather than proof).
"""
