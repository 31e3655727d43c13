"""Campaigns: thousands of closed-loop flights over seeds, model errors and faults, on Dask.

``spec`` reads and checks a campaign file and expands it into runs; ``runner`` flies one run
(the Dask task) into its row; ``store`` keeps the rows as Parquet; ``engine`` runs a campaign on
a Dask cluster; ``summary`` tells what it found (pass rates per axis, the worst runs and their
replay commands, plots); ``cli`` is ``flightnode campaign``.
"""
