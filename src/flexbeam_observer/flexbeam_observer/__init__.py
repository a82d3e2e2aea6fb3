"""The flexbeam observer of eqs. 22-25 (output-injection sign corrected)."""
