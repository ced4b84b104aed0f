"""Evaluations of the whole pipeline on the digital twin (the paper's tables) and its latency."""
