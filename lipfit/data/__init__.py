"""Data: the domain D, datasets (sampled, imported or from arrays) and their exact L_data."""
