"""Reading and writing files: one way to open an input (``input_file``), one TOML reader, one CSV
writer, atomic writes."""
