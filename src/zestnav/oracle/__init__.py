"""oracle stage of ZeST-Nav."""
