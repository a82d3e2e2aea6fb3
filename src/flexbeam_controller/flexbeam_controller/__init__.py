"""The flexbeam controller: the observer-based joint law of eq. 51 and variants."""
