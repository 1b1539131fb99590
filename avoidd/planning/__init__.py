"""Path planners behind one small interface (see base.py)."""
