"""The command line, the demo, plots, the viewer and the benchmarks (never imported by the library)."""
