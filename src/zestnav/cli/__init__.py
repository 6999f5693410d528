"""cli stage of ZeST-Nav."""
