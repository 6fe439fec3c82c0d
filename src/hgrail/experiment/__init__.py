"""Experiments: the driver that runs one system on one scenario, its evaluation, and the run folder."""
