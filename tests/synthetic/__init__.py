"""Independent synthetic-recording generator for evaluating the diagnosis (see model.py)."""
