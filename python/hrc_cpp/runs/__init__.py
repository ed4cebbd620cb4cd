"""Runs and their configuration: the run configuration of ``hrc run`` (config), the
simulated-worker profiles (profiles), the study protocol in small (study), and the LCM TCP
hub a run's processes talk through (hub)."""
