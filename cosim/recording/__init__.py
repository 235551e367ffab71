"""MCAP recording of runs (the recorder) and reading logs back (the reader)."""
