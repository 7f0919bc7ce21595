"""Host tools: flash the board, record telemetry, plot runs."""
