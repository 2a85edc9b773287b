"""Scripted HC/TT policies, the paper's evaluation suites, reports and plots (``tt-eval``)."""
