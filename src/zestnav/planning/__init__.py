"""planning stage of ZeST-Nav."""
