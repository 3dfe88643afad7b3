"""Task definitions, one module per scenario; ``sims.SCENARIOS`` registers their runs."""
