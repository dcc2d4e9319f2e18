"""figures - pictures and pages of runs: the paper's Figures 6-8 (paper.py, plot.py), animations, the HTML report."""
