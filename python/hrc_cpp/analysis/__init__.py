"""Logs and analysis: the cell's LCM logs as DataFrames, summaries and exports (logs), a
task's timeline figure (timeline), and figures of a fitted cell model (plots)."""
