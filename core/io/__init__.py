"""Reading and writing files: one TOML reader, one CSV writer, atomic writes."""
