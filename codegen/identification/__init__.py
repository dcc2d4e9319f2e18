"""identification - the plant identified from logged runs: joint friction from step responses (the paper's §4.1)
and the links' and motors' inertial parameters (issue 25).

logs.py reads and checks the logs (and filters and differentiates them for inertial identification), fit.py
fits the friction by least squares, report.py writes the TOML, the figure, the summary and the identified
mechanism file; identify.py is the friction's whole route, from an experiment and its logs to the fit.
base_params.py finds the base inertial parameters, inertial_fit.py fits them and a physically consistent set of
standard ones, inertial.py is that route from logs to the identified file; excitation.py designs excitation
trajectories.
"""
