"""sim stage of ZeST-Nav."""
