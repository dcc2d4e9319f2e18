"""friction - the plant's joint friction identified from step-response logs (the paper's §4.1), and the numerical
core of inertial identification (issue 25).

logs.py reads and checks the logs (and filters and differentiates them for inertial identification), fit.py
fits the friction by least squares, report.py writes the TOML, the figure, the summary and the identified
mechanism file; identify.py is the friction's whole route, from an experiment and its logs to the fit.
inertial_fit.py fits the base parameters and a physically consistent set of standard ones; excitation.py designs
excitation trajectories.
"""
