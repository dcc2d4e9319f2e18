"""friction - the plant's joint friction identified from step-response logs (the paper's §4.1).

logs.py reads and checks the logs, fit.py fits by least squares, report.py writes the TOML, the figure and
the summary; identify.py is the whole route, from an experiment and its logs to the fit.
"""
