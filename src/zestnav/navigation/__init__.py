"""navigation stage of ZeST-Nav."""
