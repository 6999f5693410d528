"""risk stage of ZeST-Nav."""
