"""Models, references, the closed loop and its metrics.

Importing ``sim`` imports neither meshcat nor matplotlib.
"""
