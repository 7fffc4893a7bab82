"""Views of finished runs: matplotlib figures, meshcat replays, and the CLI.

Importing ``viz`` imports neither meshcat nor matplotlib; the modules that
need them import them inside and say what to install when they are missing.
"""
