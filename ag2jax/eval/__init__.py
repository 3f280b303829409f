"""Evaluation helpers: the result writer every benchmark script uses (``results``)."""
