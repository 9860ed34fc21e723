"""Command-line mains (thin: argument parsing and display over the library modules)."""
