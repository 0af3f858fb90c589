"""Experiments and reports: open-loop runs, closed-loop runs, Table 2 and the figures."""
