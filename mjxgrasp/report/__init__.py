"""Reports: statistics, result columns and files, tables, plots. Imports only the base."""
