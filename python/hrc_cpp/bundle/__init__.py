"""The cell-model bundle (model): its files, written atomically and validated on load."""
