"""One algorithm a file: ``bc`` (behaviour cloning), ``dagger`` (DAgger and HG-DAgger)."""
