"""Studies of many offline learning experiments (``ilc-sweep``)."""
