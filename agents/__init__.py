"""SB3 training CLI, callbacks and evaluation of trained agents (issue: learned gains; not built yet)."""
