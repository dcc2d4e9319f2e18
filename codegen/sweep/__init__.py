"""sweep - many closed-loop runs over gains and uncertainty, on Dask: plan, run, measure, store, plot.

engine.py plans runs into chunks and runs them in C on Dask workers; metrics.py measures one run;
certify.py adds Theorem 2.1's columns; store.py keeps the rows (resumable chunks, Parquet or CSV);
plot.py draws heat maps of a results file. The sweep file itself is spec/sweep.py.
"""
