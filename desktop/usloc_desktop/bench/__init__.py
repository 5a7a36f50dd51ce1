"""`usloc bench` providers: each module's run(args) returns a dict of figures. The mp_*.py files
are MicroPython scripts the providers run on the unix port, not modules for CPython."""
