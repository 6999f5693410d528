"""control stage of ZeST-Nav."""
