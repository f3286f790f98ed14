"""cepb-annotate: annotate the starting photo of a CEPB clutter trial and score the run."""

__version__ = "0.1.0"
