"""perception stage of ZeST-Nav."""
