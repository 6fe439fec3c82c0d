"""The report of an experiment (SPEC §7): reads only run folders, writes figures, tables and HTML."""
