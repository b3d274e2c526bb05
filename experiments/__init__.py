"""Everything that measures accuracy: simulated trials, Table II, CRLB, held-out studies,
real-data replay and trace evaluation, their plots and CLIs."""
