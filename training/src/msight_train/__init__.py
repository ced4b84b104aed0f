"""Training code for MSight models (torch lives only here)."""
